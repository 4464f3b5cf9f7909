// Tests of proto/translation: core samples survive core → proto → core in every time scale,
// INS Euler columns mean Z-Y-X angles in degrees, the Earth orientation configuration round
// trips with absent constants staying absent, and bad columns are refused naming the field and
// the sample index.
#include "proto/translation.h"

#include <cmath>
#include <vector>

#include "Eigen/Geometry"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::kAlgebraToleranceRad;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::ElementsAre;
using ::testing::FieldsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

constexpr int64_t kSecond = 1'000'000'000;
// 2019-08-20T20:00:00 UTC: MJD 58715, 72,000 s into the day, TAI − UTC = 37 s; POSIX 1566331200.
constexpr int64_t kTaiNs = (58715 - 36204) * 86'400 * kSecond + (72'000 + 37) * kSecond;
constexpr int64_t kPosixNs = 1'566'331'200 * kSecond;
// Degrees → radians → degrees and back moves a latitude by a few ulp: 1e-15 rad is 6 nm.
constexpr double kAngleRoundTripRad = 1e-15;

IhdstSample Ihdst(int64_t ns, double angle_rad, bool valid) {
  IhdstSample s;
  s.t = TaiTime{ns};
  s.q_is = Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, Eigen::Vector3d(1, -2, 3).normalized()));
  s.valid = valid;
  return s;
}

InsSample Ins(int64_t ns, double angle_rad) {
  InsSample s;
  s.t = TaiTime{ns};
  s.position = {.lat_rad = -33.9 * M_PI / 180, .lon_rad = 151.2 * M_PI / 180, .alt_m = 10'668.25};
  s.q_ng = Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, Eigen::Vector3d(0.3, 0.1, -1).normalized()));
  return s;
}

TEST(Translation, IhdstSamplesRoundTripInEveryScale) {
  // Angles up to 3 rad, so w changes sign; the middle sample invalid.
  const std::vector<IhdstSample> in = {Ihdst(kTaiNs, 0.1, true), Ihdst(kTaiNs + 40'000'000, 2.0, true),
                                       Ihdst(kTaiNs + 80'000'000, -3.0, false),
                                       Ihdst(kTaiNs + 120'000'000, 1e-9, true)};
  for (TimeScale scale : {TimeScale::kGps, TimeScale::kTai, TimeScale::kTt, TimeScale::kUtc}) {
    SCOPED_TRACE(TimeScaleName(scale));
    v1::IhdstColumns columns;
    for (const IhdstSample& s : in) ASSERT_THAT(IhdstToProto(s, scale, &columns), IsOk());
    // Valid flags are sent once one sample is invalid, with those before it filled in.
    EXPECT_THAT(columns.valid(), ElementsAre(true, true, false, true));
    const absl::StatusOr<std::vector<IhdstSample>> out = IhdstFromProto(columns, scale, "batch.ihdst", nullptr);
    ASSERT_THAT(out, IsOk());
    ASSERT_EQ(out->size(), in.size());
    for (size_t i = 0; i < in.size(); ++i) {
      EXPECT_EQ((*out)[i].t.ns, in[i].t.ns);
      EXPECT_THAT((*out)[i].q_is, RotationNear(in[i].q_is, kAlgebraToleranceRad));
      EXPECT_EQ((*out)[i].valid, in[i].valid);
    }
  }
  // All valid: no valid column at all.
  v1::IhdstColumns all_valid;
  ASSERT_THAT(IhdstToProto(in[0], TimeScale::kTai, &all_valid), IsOk());
  EXPECT_THAT(all_valid.valid(), IsEmpty());
}

TEST(Translation, TimeNsCountsFromTheEpochOfEachScale) {
  v1::IhdstColumns c;
  for (TimeScale scale : {TimeScale::kTai, TimeScale::kGps, TimeScale::kTt, TimeScale::kUtc}) {
    ASSERT_THAT(IhdstToProto(Ihdst(kTaiNs, 0.1, true), scale, &c), IsOk());
  }
  // GPS: 8040 days later and 19 s behind TAI; TT: 32.184 s ahead; UTC: POSIX.
  EXPECT_THAT(c.time_ns(),
              ElementsAre(kTaiNs, kTaiNs - (8040LL * 86'400 + 19) * kSecond, kTaiNs + 32'184'000'000, kPosixNs));
  // An instant inside the leap second at the end of 2016 (23:59:60.5 UTC) has no POSIX time.
  const int64_t leap = (57753 - 36204) * 86'400 * kSecond + (86'400 + 36) * kSecond + kSecond / 2;
  v1::IhdstColumns out;
  EXPECT_THAT(IhdstToProto(Ihdst(leap, 0.1, true), TimeScale::kUtc, &out),
              StatusIs(absl::StatusCode::kOutOfRange, HasSubstr("inside a leap second")));
  EXPECT_THAT(IhdstToProto(Ihdst(leap, 0.1, true), TimeScale::kGps, &out), IsOk());
  // The enum itself, both ways; UNSPECIFIED is GPS.
  for (TimeScale scale : {TimeScale::kGps, TimeScale::kTai, TimeScale::kTt, TimeScale::kUtc}) {
    EXPECT_EQ(*TimeScaleFromProto(TimeScaleToProto(scale), "f"), scale);
  }
  EXPECT_EQ(*TimeScaleFromProto(v1::TIME_SCALE_UNSPECIFIED, "f"), TimeScale::kGps);
  EXPECT_THAT(TimeScaleFromProto(99, "config.time_scale"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("config.time_scale = 99; not a TimeScale value")));
}

TEST(Translation, InsSamplesRoundTripAsQuaternions) {
  const std::vector<InsSample> in = {Ins(kTaiNs, 0.2), Ins(kTaiNs + 10'000'000, -2.9)};
  v1::InsColumns columns;
  for (const InsSample& s : in) ASSERT_THAT(InsToProto(s, TimeScale::kUtc, &columns), IsOk());
  EXPECT_THAT(columns.time_ns(), ElementsAre(kPosixNs, kPosixNs + 10'000'000));
  EXPECT_DOUBLE_EQ(columns.lat_deg(0), -33.9);
  EXPECT_DOUBLE_EQ(columns.lon_deg(0), 151.2);
  EXPECT_EQ(columns.alt_m(0), 10'668.25);
  EXPECT_THAT(columns.roll_deg(), IsEmpty());
  const absl::StatusOr<std::vector<InsSample>> out = InsFromProto(columns, TimeScale::kUtc, "batch.ins", nullptr);
  ASSERT_THAT(out, IsOk());
  ASSERT_EQ(out->size(), 2u);
  for (size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ((*out)[i].t.ns, in[i].t.ns);
    EXPECT_NEAR((*out)[i].position.lat_rad, in[i].position.lat_rad, kAngleRoundTripRad);
    EXPECT_NEAR((*out)[i].position.lon_rad, in[i].position.lon_rad, kAngleRoundTripRad);
    EXPECT_EQ((*out)[i].position.alt_m, in[i].position.alt_m);
    EXPECT_THAT((*out)[i].q_ng, RotationNear(in[i].q_ng, kAlgebraToleranceRad));
  }
}

TEST(Translation, InsEulerColumnsAreZyxDegrees) {
  v1::InsColumns c;
  c.add_time_ns(kTaiNs);
  c.add_lat_deg(34.2);
  c.add_lon_deg(108.9);
  c.add_alt_m(4000);
  c.add_roll_deg(10);
  c.add_pitch_deg(-20);
  c.add_yaw_deg(250);
  const absl::StatusOr<std::vector<InsSample>> out = InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr);
  ASSERT_THAT(out, IsOk());
  ASSERT_EQ(out->size(), 1u);
  // C = Rz(yaw) · Ry(pitch) · Rx(roll), built here with Eigen's axis-angle product.
  const double d = M_PI / 180;
  const Eigen::Quaterniond want = Eigen::AngleAxisd(250 * d, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(-20 * d, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(10 * d, Eigen::Vector3d::UnitX());
  EXPECT_THAT((*out)[0].q_ng, RotationNear(want, kAlgebraToleranceRad));
  EXPECT_NEAR((*out)[0].position.lat_rad, 34.2 * d, kAngleRoundTripRad);
  EXPECT_EQ((*out)[0].t.ns, kTaiNs);
}

TEST(Translation, EarthOrientationConfigRoundTrips) {
  const std::vector<EopRow> rows = {
      {.mjd = 58714, .ut1_minus_utc_s = -0.1873, .xp_arcsec = 0.2011, .yp_arcsec = 0.4102},
      {.mjd = 58715, .ut1_minus_utc_s = -0.1881, .xp_arcsec = 0.2024, .yp_arcsec = 0.4087, .predicted = true}};
  v1::EarthOrientationConfig proto;
  EarthOrientationToProto(rows, {.ut1_minus_utc_s = -0.2, .xp_arcsec = std::nullopt, .yp_arcsec = 0.0}, &proto);
  EXPECT_TRUE(proto.has_dut1_s());
  EXPECT_FALSE(proto.has_xp_arcsec());  // absent stays absent, not 0
  EXPECT_TRUE(proto.has_yp_arcsec());   // a given 0 stays given
  proto.set_error_outside_table(true);
  const absl::StatusOr<SessionEarthOrientation> eo =
      EarthOrientationFromProto(proto, nullptr, "config.earth_orientation");
  ASSERT_THAT(eo, IsOk());
  ASSERT_TRUE(eo->own_table.has_value());
  EXPECT_THAT(eo->own_table->rows(), ElementsAre(FieldsAre(58714, -0.1873, 0.2011, 0.4102, false),
                                                 FieldsAre(58715, -0.1881, 0.2024, 0.4087, true)));
  EXPECT_EQ(eo->constants.ut1_minus_utc_s, -0.2);
  EXPECT_FALSE(eo->constants.xp_arcsec.has_value());
  EXPECT_EQ(eo->constants.yp_arcsec, 0.0);
  EXPECT_EQ(eo->outside, EopOutsidePolicy::kError);
  EXPECT_EQ(eo->Provider().table(), &*eo->own_table);
  // No rows: the server's table serves, and the default policy holds the nearest row.
  const EopTable server = *EopTable::FromRows(rows, "server");
  const absl::StatusOr<SessionEarthOrientation> bare =
      EarthOrientationFromProto(v1::EarthOrientationConfig(), &server, "config.earth_orientation");
  ASSERT_THAT(bare, IsOk());
  EXPECT_FALSE(bare->own_table.has_value());
  EXPECT_EQ(bare->Provider().table(), &server);
  EXPECT_EQ(bare->outside, EopOutsidePolicy::kNearestWithWarning);
  v1::EarthOrientationConfig nan;
  nan.set_xp_arcsec(std::nan(""));
  EXPECT_THAT(EarthOrientationFromProto(nan, nullptr, "config.earth_orientation"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("config.earth_orientation.xp_arcsec = nan")));
}

// Twenty unit IHDST samples, 40 ms apart.
v1::IhdstColumns TwentyIhdst() {
  v1::IhdstColumns c;
  for (int i = 0; i < 20; ++i) {
    c.add_time_ns(kTaiNs + i * 40'000'000LL);
    c.add_q_is_w(1);
    c.add_q_is_x(0);
    c.add_q_is_y(0);
    c.add_q_is_z(0);
  }
  return c;
}

v1::InsColumns FiveInsEuler() {
  v1::InsColumns c;
  for (int i = 0; i < 5; ++i) {
    c.add_time_ns(kTaiNs + i * 10'000'000LL);
    c.add_lat_deg(34.2);
    c.add_lon_deg(108.9);
    c.add_alt_m(4000);
    c.add_roll_deg(1);
    c.add_pitch_deg(2);
    c.add_yaw_deg(3);
  }
  return c;
}

TEST(Translation, BadIhdstColumnsAreRefusedNamingTheFieldAndIndex) {
  ASSERT_THAT(IhdstFromProto(TwentyIhdst(), TimeScale::kTai, "batch.ihdst", nullptr), IsOk());
  v1::IhdstColumns c = TwentyIhdst();
  c.mutable_q_is_x()->RemoveLast();
  EXPECT_THAT(IhdstFromProto(c, TimeScale::kTai, "batch.ihdst", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("batch.ihdst.q_is_x has 19 values; batch.ihdst.time_ns has 20")));
  c = TwentyIhdst();
  c.add_valid(true);
  EXPECT_THAT(IhdstFromProto(c, TimeScale::kTai, "batch.ihdst", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ihdst.valid has 1 values")));
  c = TwentyIhdst();
  c.set_q_is_w(17, 0.93);
  EXPECT_THAT(IhdstFromProto(c, TimeScale::kTai, "batch.ihdst", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("batch.ihdst[17].q_is norm = 0.93; must be within 1e-06 of 1")));
  c = TwentyIhdst();
  c.set_q_is_z(3, std::nan(""));
  EXPECT_THAT(IhdstFromProto(c, TimeScale::kTai, "batch.ihdst", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ihdst[3].q_is.z = nan")));
}

TEST(Translation, BadInsColumnsAreRefusedNamingTheFieldAndIndex) {
  ASSERT_THAT(InsFromProto(FiveInsEuler(), TimeScale::kTai, "batch.ins", nullptr), IsOk());
  v1::InsColumns c = FiveInsEuler();
  c.set_pitch_deg(4, 91);
  EXPECT_THAT(
      InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ins[4].pitch_deg = 91; must be within [-90, 90]")));
  c = FiveInsEuler();
  c.set_lat_deg(2, 90.5);
  EXPECT_THAT(InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ins[2].lat_deg = 90.5")));
  c = FiveInsEuler();
  c.mutable_yaw_deg()->RemoveLast();
  EXPECT_THAT(InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("batch.ins.yaw_deg has 4 values; batch.ins.time_ns has 5")));
  c = FiveInsEuler();
  c.add_q_ng_w(1);
  EXPECT_THAT(InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ins: give the attitude as either")));
  c.clear_roll_deg();
  c.clear_pitch_deg();
  c.clear_yaw_deg();
  c.clear_q_ng_w();
  EXPECT_THAT(InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("not neither")));
  // A non-unit INS quaternion, named as such.
  for (int i = 0; i < 5; ++i) {
    c.add_q_ng_w(i == 1 ? 1.1 : 1);
    c.add_q_ng_x(0);
    c.add_q_ng_y(0);
    c.add_q_ng_z(0);
  }
  EXPECT_THAT(InsFromProto(c, TimeScale::kTai, "batch.ins", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("batch.ins[1].q_ng norm = 1.1")));
}

}  // namespace
}  // namespace starref

namespace starref {
namespace {

// The proto's DiagnosisCause values are the core's in order (DiagnosisCauseToProto): each name
// must match, so a cause added to one and not the other fails here.
TEST(DiagnosisCauseToProto, EveryCauseHasTheProtoValueOfItsName) {
  for (int k = 0;; ++k) {
    const auto cause = static_cast<DiagnosisCause>(k);
    const absl::string_view name = DiagnosisCauseName(cause);
    EXPECT_EQ(v1::DiagnosisCause_Name(DiagnosisCauseToProto(cause)), absl::StrCat("DIAGNOSIS_CAUSE_", name));
    if (cause == DiagnosisCause::kClockDrift) break;
  }
  EXPECT_EQ(v1::DiagnosisCause_descriptor()->value_count(), static_cast<int>(DiagnosisCause::kClockDrift) + 2);
}

}  // namespace
}  // namespace starref
