// Tests of the inertial → NED chain against the reference vectors of shared/reference/frames
// (copied to tests/data/frames/vectors.csv) and against ERFA's direct chain.
#include "core/frames.h"

#include <cmath>
#include <fstream>
#include <random>
#include <vector>

#include "core/rotation.h"
#include "core/units.h"
#include "formats/csv_reader.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::kInterpolationToleranceMicroarcsec;
using ::starref::testing::kReferenceToleranceMas;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

// Both TTs are two-part Julian dates of a millisecond ISO time, each good to ~1e-16 day (10 ps):
// 1 µs is far below a wrong leap second or TT − TAI.
constexpr double kTtToleranceS = 1e-6;
// A polar motion xp is a rotation by exactly xp (s′ is common to both sides): 1 µas leaves the
// chain's rounding (~2e-11″) a wide margin.
constexpr double kPolarMotionToleranceArcsec = 1e-6;
// Entries of a rotation matrix from a quaternion at exact angles: a few ulp of 1.
constexpr double kDirectionCosineTolerance = 1e-15;
// ECEF positions of ~6.4e6 m round at ~1e-9 m: 1 µm.
constexpr double kEcefHeightToleranceM = 1e-6;
// A unit vector by two routes through the frame chain: a few dozen roundings of ~1e-16 rad.
constexpr double kBoresightToleranceRad = 1e-14;

struct VectorRow {
  int case_id;
  std::string utc_iso;
  double tt_jd1, tt_jd2;
  double lat_deg, lon_deg, alt_m, dut1_s, xp_arcsec, yp_arcsec;
  Eigen::Quaterniond qa, qb;
};

std::vector<VectorRow> ReadVectors() {
  const std::string path = std::string(STARREF_TEST_DATA_DIR) + "/frames/vectors.csv";
  std::ifstream in(path);
  absl::StatusOr<CsvReader> csv = CsvReader::Open(&in, path);
  EXPECT_THAT(csv, IsOk());
  std::vector<VectorRow> rows;
  if (!csv.ok()) return rows;
  const auto col = [&](const char* name) { return *csv->RequiredColumn(name); };
  const auto num = [&](const char* name) { return *csv->Number(col(name)); };
  while (csv->Next()) {
    VectorRow r;
    r.case_id = static_cast<int>(num("case"));
    r.utc_iso = std::string(csv->Field(col("utc_iso")));
    r.tt_jd1 = num("tt_jd1");
    r.tt_jd2 = num("tt_jd2");
    r.lat_deg = num("lat_deg");
    r.lon_deg = num("lon_deg");
    r.alt_m = num("alt_m");
    r.dut1_s = num("dut1_s");
    r.xp_arcsec = num("xp_arcsec");
    r.yp_arcsec = num("yp_arcsec");
    r.qa = Eigen::Quaterniond(num("qa_w"), num("qa_x"), num("qa_y"), num("qa_z"));
    r.qb = Eigen::Quaterniond(num("qb_w"), num("qb_x"), num("qb_y"), num("qb_z"));
    rows.push_back(r);
  }
  return rows;
}

TEST(ReferenceVectors, BothModelsReproduceTheirColumnInEveryRow) {
  const std::vector<VectorRow> rows = ReadVectors();
  ASSERT_EQ(rows.size(), 103u);
  ReferenceConverter paper(FrameModel::kPaper);
  ReferenceConverter iau2006(FrameModel::kIau2006);
  double worst_a_mas = 0, worst_b_mas = 0;
  int leap_second_rows = 0;
  for (const VectorRow& r : rows) {
    SCOPED_TRACE(absl::StrFormat("case %d, %s, lat %g lon %g", r.case_id, r.utc_iso, r.lat_deg, r.lon_deg));
    absl::StatusOr<TaiTime> t = ParseIsoUtc(r.utc_iso, nullptr);
    ASSERT_THAT(t, IsOk());
    if (r.utc_iso.find(":60") != std::string::npos) ++leap_second_rows;
    // Our TT from the ISO string agrees with the reference's own TT to 1 µs.
    const JulianDate tt = TtJulianDate(*t);
    EXPECT_NEAR(((tt.jd1 - r.tt_jd1) + (tt.jd2 - r.tt_jd2)) * 86400.0, 0.0, kTtToleranceS);

    absl::StatusOr<double> ut1_minus_tai = Ut1MinusTai(*t, r.dut1_s, nullptr);
    ASSERT_THAT(ut1_minus_tai, IsOk());
    const EarthOrientation eo{*ut1_minus_tai, r.xp_arcsec * kArcsecToRad, r.yp_arcsec * kArcsecToRad};
    absl::StatusOr<GeodeticPosition> p = GeodeticFromDegrees(r.lat_deg, r.lon_deg, r.alt_m, "row");
    ASSERT_THAT(p, IsOk());
    const Eigen::Quaterniond qa = paper.Qni(*t, *p, eo);
    const Eigen::Quaterniond qb = iau2006.Qni(*t, *p, eo);
    EXPECT_THAT(qa, RotationNear(r.qa, kReferenceToleranceMas * kMasToRad));
    EXPECT_THAT(qb, RotationNear(r.qb, kReferenceToleranceMas * kMasToRad));
    worst_a_mas = std::max(worst_a_mas, AngleBetween(qa, r.qa) * kRadToMas);
    worst_b_mas = std::max(worst_b_mas, AngleBetween(qb, r.qb) * kRadToMas);
  }
  EXPECT_GE(leap_second_rows, 1);
  std::printf("worst over %zu rows: paper %.6f mas, iau2006 %.6f mas\n", rows.size(), worst_a_mas, worst_b_mas);
}

TEST(ReferenceConverter, InterpolatedChainMatchesErfaDirectWithinOneMicroarcsecond) {
  // Random instants from 2000 to 2030 plus a dense day, both models, with polar motion.
  std::mt19937_64 rng(20261212);
  std::uniform_real_distribution<double> day(0, 30 * 365.25);
  std::uniform_real_distribution<double> pm(-0.6, 0.6);
  std::uniform_real_distribution<double> dut(-0.9, 0.9);
  const TaiTime j2000{(51544 - kMjdTaiEpoch) * kNanosPerDay};
  for (FrameModel model : {FrameModel::kIau2006, FrameModel::kPaper}) {
    ReferenceConverter converter(model);
    double worst = 0;
    for (int i = 0; i < 3000; ++i) {
      const double d = i < 1500 ? day(rng) : 7000.0 + (i - 1500) / 1500.0;
      const TaiTime t{j2000.ns + static_cast<int64_t>(d * 86400e9)};
      const EarthOrientation eo{dut(rng) - 32.0, pm(rng) * kArcsecToRad, pm(rng) * kArcsecToRad};
      const double angle = AngleBetween(converter.Qei(t, eo), QeiDirect(model, t, eo));
      worst = std::max(worst, angle * kRadToMicroarcsec);
    }
    EXPECT_LT(worst, kInterpolationToleranceMicroarcsec) << FrameModelName(model);
    std::printf("%s: worst interpolation error %.4g uas\n", std::string(FrameModelName(model)).c_str(), worst);
  }
}

// Grid nodes are shared between converters across the process: converters of both models and of
// two grid steps, taking turns at the same instants, each still match ERFA's direct chain (a node
// of one handed to another would be off by arcseconds to degrees).
TEST(ReferenceConverter, ConvertersOfEachModelAndGridStepKeepTheirOwnNodes) {
  const TaiTime start{(60000 - kMjdTaiEpoch) * kNanosPerDay};
  const EarthOrientation eo{-37.2, 0.1 * kArcsecToRad, 0.3 * kArcsecToRad};
  std::vector<std::pair<FrameModel, double>> kinds = {{FrameModel::kIau2006, 3600.0},
                                                      {FrameModel::kPaper, 3600.0},
                                                      {FrameModel::kIau2006, 900.0},
                                                      {FrameModel::kPaper, 900.0}};
  std::vector<ReferenceConverter> converters;
  for (const auto& [model, step] : kinds) converters.emplace_back(model, AberrationTerms{}, step);
  for (int i = 0; i < 400; ++i) {
    const TaiTime t{start.ns + static_cast<int64_t>(i) * 97'000'000'000};  // 97 s apart, 11 h in all
    for (size_t k = 0; k < converters.size(); ++k) {
      const FrameModel model = kinds[k].first;
      const double angle = AngleBetween(converters[k].Qei(t, eo), QeiDirect(model, t, eo));
      ASSERT_LT(angle * kRadToMicroarcsec, kInterpolationToleranceMicroarcsec)
          << FrameModelName(model) << " grid " << kinds[k].second << " s, i = " << i;
    }
  }
}

TEST(ReferenceConverter, PaperModelIgnoresPolarMotionAndIau2006DoesNot) {
  const TaiTime t{(59000 - kMjdTaiEpoch) * kNanosPerDay};
  const EarthOrientation none{-37.0, 0, 0};
  const EarthOrientation pm{-37.0, 0.5 * kArcsecToRad, 0};
  ReferenceConverter paper(FrameModel::kPaper), iau(FrameModel::kIau2006);
  EXPECT_EQ(AngleBetween(paper.Qei(t, none), paper.Qei(t, pm)), 0.0);
  EXPECT_NEAR(AngleBetween(iau.Qei(t, none), iau.Qei(t, pm)) * kRadToArcsec, 0.5, kPolarMotionToleranceArcsec);
}

// C_e^n written out from the reference README, with std::sin and std::cos.
Eigen::Matrix3d NedClosedForm(double lat, double lon) {
  const double sl = std::sin(lat), cl = std::cos(lat), so = std::sin(lon), co = std::cos(lon);
  Eigen::Matrix3d m;
  m << -sl * co, -sl * so, cl, -so, co, 0, -cl * co, -cl * so, -sl;
  return m;
}

TEST(Qne, MatchesTheClosedFormAtTheEquatorPolesAndAntimeridian) {
  for (double lat : {0.0, 90.0, -90.0, 45.0, -33.9, 89.999999}) {
    for (double lon : {0.0, 180.0, -180.0, 90.0, -90.0, 151.2, 359.9}) {
      SCOPED_TRACE(absl::StrFormat("lat %g lon %g", lat, lon));
      const GeodeticPosition p = *GeodeticFromDegrees(lat, lon, 0, "p");
      const Eigen::Quaterniond expected(NedClosedForm(lat * kDegToRad, lon * kDegToRad));
      EXPECT_THAT(Qne(p), RotationNear(expected, 1e-14));
    }
  }
  // At the north pole, down is −z_e whatever the longitude; at the equator on the prime meridian
  // north is +z_e, east +y_e, down −x_e.
  const auto c = [](double lat, double lon) { return Qne(*GeodeticFromDegrees(lat, lon, 0, "p")).toRotationMatrix(); };
  EXPECT_NEAR((c(90, 37).row(2) - Eigen::RowVector3d(0, 0, -1)).norm(), 0, kDirectionCosineTolerance);
  EXPECT_NEAR((c(0, 0) - (Eigen::Matrix3d() << 0, 0, 1, 0, 1, 0, -1, 0, 0).finished()).norm(), 0,
              kDirectionCosineTolerance);
  // Longitude ±180° is one meridian.
  EXPECT_THAT(Qne(*GeodeticFromDegrees(12, 180, 0, "p")),
              RotationNear(Qne(*GeodeticFromDegrees(12, -180, 0, "p")), 1e-15));
}

TEST(Qne, HeightDoesNotChangeTheGeodeticFrameButMovesThePosition) {
  const GeodeticPosition low = *GeodeticFromDegrees(34.2, 108.9, 0, "p");
  const GeodeticPosition high = *GeodeticFromDegrees(34.2, 108.9, 12000, "p");
  EXPECT_THAT(Qne(high), RotationNear(Qne(low), 0.0));
  EXPECT_NEAR((EcefPosition(high) - EcefPosition(low)).norm(), 12000, kEcefHeightToleranceM);
}

TEST(ReferenceConverter, QnsComposesAndIgnoresTheSignOfQis) {
  ReferenceConverter converter(FrameModel::kIau2006);
  const TaiTime t{(58715 - kMjdTaiEpoch) * kNanosPerDay + 72000 * kNanosPerSecond};
  const EarthOrientation eo{-37.1, 0.2 * kArcsecToRad, 0.3 * kArcsecToRad};
  const GeodeticPosition p = *GeodeticFromDegrees(34.2, 108.9, 4000, "p");
  const Eigen::Quaterniond q_is = Eigen::Quaterniond(-0.4356, 0.2045, 0.8332, -0.2723).normalized();
  const Eigen::Quaterniond flipped(-q_is.w(), -q_is.x(), -q_is.y(), -q_is.z());
  const Eigen::Quaterniond q_ns = converter.Qns(t, p, eo, q_is);
  EXPECT_THAT(converter.Qns(t, p, eo, flipped), RotationNear(q_ns, 1e-15));
  EXPECT_THAT(q_ns, RotationNear(converter.Qni(t, p, eo) * q_is, 1e-15));
  // A vector along the boresight, in NED, is C_i^n applied to its inertial direction.
  const Eigen::Vector3d boresight_i = q_is * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((q_ns * Eigen::Vector3d::UnitZ() - converter.Qni(t, p, eo) * boresight_i).norm(), 0,
              kBoresightToleranceRad);
}

TEST(GeodeticFromDegrees, RefusesImpossiblePositionsNamingTheField) {
  EXPECT_THAT(
      GeodeticFromDegrees(91, 0, 0, "InsSample[3]"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("InsSample[3].lat_deg = 91; must be within [-90, 90]")));
  EXPECT_THAT(GeodeticFromDegrees(0, NAN, 0, "p"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("p.lon_deg = nan")));
  EXPECT_THAT(GeodeticFromDegrees(0, 0, INFINITY, "p"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("p.alt_m = inf")));
  EXPECT_THAT(GeodeticFromDegrees(-90, -180, -11000, "p"), IsOk());
}

TEST(ParseFrameModel, KnowsBothModels) {
  EXPECT_EQ(*ParseFrameModel("paper"), FrameModel::kPaper);
  EXPECT_EQ(*ParseFrameModel("IAU2006"), FrameModel::kIau2006);
  EXPECT_THAT(ParseFrameModel("iau1980"), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("\"iau1980\"")));
}

}  // namespace
}  // namespace starref
