// Tests of core/eop on the shipped IERS 14 C04 excerpt and a finals2000A file made from it
// (tests/data/eop/README.md says how both were made).
#include "core/eop.h"

#include <fstream>

#include "core/units.h"
#include "formats/csv_reader.h"
#include "formats/file_util.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

const std::string kDataDir = STARREF_TEST_DATA_DIR;

// A row's own value at its epoch, or the nearest row's outside the table: only the rounding of
// adding TAI − UTC (an ulp of 37 s is 7e-15 s) and of rad ↔ arcsec remains.
constexpr double kTableValueToleranceS = 1e-12;
constexpr double kTableValueToleranceArcsec = 1e-12;
// UT1 − TAI moves by LOD-rate × 1 s ≈ 1e-8 s over the leap second: ten times that, and far from
// the 1 s jump a UT1 − UTC interpolation would make.
constexpr double kLeapSecondContinuityToleranceS = 1e-7;
// The same printed C04 values by another path (the reference's interpolation, finals2000A's
// Bulletin B, a mean by hand): rounding only, far below the series' 1e-7 s and 1e-6″ digits.
constexpr double kSameSeriesToleranceS = 1e-9;
constexpr double kSameSeriesToleranceArcsec = 1e-9;
// The same operations on the same inputs: bit for bit, as 1e-15 s is under an ulp of 37 s.
constexpr double kSameArithmeticToleranceS = 1e-15;
// 0.5″ in radians (2.4e-6 rad, an ulp is 4e-22 rad) by the same conversion: room for a few dozen ulp.
constexpr double kArcsecConversionToleranceRad = 1e-20;

const EopTable& C04() {
  static const EopTable* table = [] {
    absl::StatusOr<EopTable> t = LoadEopTable(kDataDir + "/eop/eopc04_IAU2000.2015-2022");
    EXPECT_THAT(t, IsOk());
    return new EopTable(std::move(t).value());
  }();
  return *table;
}

TaiTime Iso(const char* iso) { return *ParseIsoUtc(iso, nullptr); }

double Ut1MinusUtcAt(const EopTable& table, TaiTime t) {
  const EarthOrientation eo = *table.At(t, EopOutsidePolicy::kError, nullptr);
  const UtcDayTime utc = *UtcFromTai(t, nullptr);
  return eo.ut1_minus_tai_s + *TaiMinusUtcSeconds(utc.mjd, nullptr);
}

TEST(EopTable, ReadsTheC04ExcerptWholly) {
  const EopTable& t = C04();
  ASSERT_EQ(t.rows().size(), 2890u);
  EXPECT_EQ(t.rows().front().mjd, 57023);  // 2015-01-01
  EXPECT_EQ(t.rows().back().mjd, 59912);   // 2022-11-29
  // 2022-11-29: x = 0.149881", y = 0.189736", UT1-UTC = -0.0192085 s (last line of the file).
  EXPECT_DOUBLE_EQ(t.rows().back().xp_arcsec, 0.149881);
  EXPECT_DOUBLE_EQ(t.rows().back().yp_arcsec, 0.189736);
  EXPECT_DOUBLE_EQ(t.rows().back().ut1_minus_utc_s, -0.0192085);
}

TEST(EopTable, ReproducesEveryDailyValueAtItsEpoch) {
  const EopTable& t = C04();
  for (const EopRow& row : t.rows()) {
    const TaiTime at = *TaiFromUtc({row.mjd, 0}, nullptr);
    const EarthOrientation eo = *t.At(at, EopOutsidePolicy::kError, nullptr);
    ASSERT_NEAR(Ut1MinusUtcAt(t, at), row.ut1_minus_utc_s, kTableValueToleranceS) << row.mjd;
    ASSERT_NEAR(eo.xp_rad * kRadToArcsec, row.xp_arcsec, kTableValueToleranceArcsec) << row.mjd;
    ASSERT_NEAR(eo.yp_rad * kRadToArcsec, row.yp_arcsec, kTableValueToleranceArcsec) << row.mjd;
  }
}

TEST(EopTable, Ut1IsContinuousAcrossTheLeapSecondAndUt1MinusUtcJumps) {
  const EopTable& t = C04();
  const TaiTime before = Iso("2016-12-31T23:59:59.999");
  const TaiTime inside = Iso("2016-12-31T23:59:60.5");
  const TaiTime after = Iso("2017-01-01T00:00:00.001");
  const auto ut1_tai = [&](TaiTime x) { return t.At(x, EopOutsidePolicy::kError, nullptr)->ut1_minus_tai_s; };
  // UT1 − TAI changes by LOD-rate × 1 s ≈ 1e-8 s over the leap second; never by a second.
  EXPECT_NEAR(ut1_tai(after) - ut1_tai(before), 0, kLeapSecondContinuityToleranceS);
  EXPECT_NEAR(ut1_tai(inside) - ut1_tai(before), 0, kLeapSecondContinuityToleranceS);
  EXPECT_NEAR(Ut1MinusUtcAt(t, after) - Ut1MinusUtcAt(t, before), 1.0, kLeapSecondContinuityToleranceS);
  // Mid-day on the leap-second day the value is the mean of the two days' UT1 − TAI
  // (C04: 2016-12-31 −0.4077492 s, 2017-01-01 +0.5912977 s), not of their UT1 − UTC.
  // That day has 86401 s, so its midpoint is 12:00:00.5.
  const double expected = 0.5 * ((-0.4077492 - 36) + (0.5912977 - 37));
  const TaiTime midday = *TaiFromUtc({57753, kNanosPerDay / 2 + kNanosPerSecond / 2}, nullptr);
  EXPECT_NEAR(ut1_tai(midday), expected, kSameSeriesToleranceS);
}

TEST(EopTable, MatchesTheReferenceVectorsEopInputs) {
  // tests/data/frames/vectors.csv gives, for rows marked IERS_C04, UT1 − UTC and polar motion
  // interpolated from the same C04 series by the reference's own code.
  const std::string path = kDataDir + "/frames/vectors.csv";
  std::ifstream in(path);
  CsvReader csv = *CsvReader::Open(&in, path);
  int compared = 0;
  while (csv.Next()) {
    if (csv.Field(*csv.Column("eop_source")) != "IERS_C04") continue;
    const TaiTime t = Iso(std::string(csv.Field(*csv.Column("utc_iso"))).c_str());
    if (t < *TaiFromUtc({57023, 0}, nullptr)) continue;  // before the excerpt
    ++compared;
    SCOPED_TRACE(std::string(csv.Field(*csv.Column("utc_iso"))));
    const EarthOrientation eo = *C04().At(t, EopOutsidePolicy::kError, nullptr);
    const double dut1 = *csv.Number(*csv.Column("dut1_s"));
    EXPECT_NEAR(eo.ut1_minus_tai_s, *Ut1MinusTai(t, dut1, nullptr), kSameSeriesToleranceS);
    EXPECT_NEAR(eo.xp_rad * kRadToArcsec, *csv.Number(*csv.Column("xp_arcsec")), kSameSeriesToleranceArcsec);
    EXPECT_NEAR(eo.yp_rad * kRadToArcsec, *csv.Number(*csv.Column("yp_arcsec")), kSameSeriesToleranceArcsec);
  }
  EXPECT_GE(compared, 10);
}

TEST(EopTable, OutsideTheTableFollowsThePolicy) {
  const EopTable& t = C04();
  const TaiTime late = Iso("2024-03-01T00:00:00");
  EXPECT_THAT(t.At(late, EopOutsidePolicy::kError, nullptr),
              StatusIs(absl::StatusCode::kOutOfRange, HasSubstr("outside the Earth orientation table")));
  Warnings warnings;
  absl::StatusOr<EarthOrientation> eo = t.At(late, EopOutsidePolicy::kNearestWithWarning, &warnings);
  ASSERT_THAT(eo, IsOk());
  EXPECT_NEAR(eo->xp_rad * kRadToArcsec, 0.149881, kTableValueToleranceArcsec);
  EXPECT_NEAR(eo->ut1_minus_tai_s, -0.0192085 - 37, kTableValueToleranceS);
  ASSERT_EQ(warnings.list().size(), 1u);
  EXPECT_THAT(warnings.list()[0], HasSubstr("MJD 57023 to 59912"));
  const TaiTime early = Iso("2014-06-01T00:00:00");
  eo = t.At(early, EopOutsidePolicy::kNearestWithWarning, &warnings);
  EXPECT_NEAR(eo->ut1_minus_tai_s, -0.4599543 - 35, kTableValueToleranceS);
}

TEST(EopTable, ReadsFinals2000APreferringBulletinBAndFlagsPredictions) {
  absl::StatusOr<EopTable> finals = LoadEopTable(kDataDir + "/eop/finals2000A.2016-12");
  ASSERT_THAT(finals, IsOk());
  ASSERT_EQ(finals->rows().size(), 31u);  // 26 with Bulletin B, 5 predictions; the last has no UT1
  for (const EopRow& row : finals->rows()) {
    const TaiTime at = *TaiFromUtc({row.mjd, 0}, nullptr);
    // Bulletin B columns hold the C04 values; Bulletin A the C04 values + 1 mas / 0.1 ms.
    EXPECT_NEAR(Ut1MinusUtcAt(*finals, at), Ut1MinusUtcAt(C04(), at), kSameSeriesToleranceS) << row.mjd;
    EXPECT_NEAR(row.xp_arcsec, C04().At(at, EopOutsidePolicy::kError, nullptr)->xp_rad * kRadToArcsec,
                kSameSeriesToleranceArcsec);
    EXPECT_NEAR(row.yp_arcsec, C04().At(at, EopOutsidePolicy::kError, nullptr)->yp_rad * kRadToArcsec,
                kSameSeriesToleranceArcsec);
  }
  EXPECT_FALSE(finals->rows().front().predicted);
  EXPECT_TRUE(finals->rows().back().predicted);
  Warnings warnings;
  ASSERT_THAT(finals->At(Iso("2017-01-13T12:00:00"), EopOutsidePolicy::kError, &warnings), IsOk());
  ASSERT_EQ(warnings.list().size(), 1u);
  EXPECT_THAT(warnings.list()[0], HasSubstr("predicted"));
}

TEST(EopTable, RefusesMalformedFilesNamingTheLine) {
  EXPECT_THAT(EopTable::Parse("", "empty.txt"), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("empty.txt")));
  EXPECT_THAT(EopTable::ParseC04("C04\n2016   1   1  57388   0.1 0.2 abc\n", "bad.c04"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("bad.c04:2:")));
  EXPECT_THAT(EopTable::ParseC04("C04\n2016   1   2  57388   0.1 0.2 0.3\n", "bad.c04"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("does not match MJD 57388")));
  EXPECT_THAT(EopTable::ParseFinals2000A("161215 5773x.00 I\n", "bad.finals"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("bad.finals:1:")));
  // An MJD in exponent form far beyond any integer (found by the fuzzer: its conversion was undefined).
  EXPECT_THAT(
      EopTable::ParseFinals2000A("461215 576E216 I  0.114806 0.000030  0.260560 0.000010  I 0.1\n", "big.finals"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("big.finals:1:")));
  EXPECT_THAT(EopTable::ParseFinals2000A("161215 -5773.00 I\n", "negative.finals"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("negative.finals:1:")));
  EXPECT_THAT(EopTable::FromRows({{57000, 0.1, 0, 0, false}, {56999, 0.1, 0, 0, false}}, "rows"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("increasing order")));
  EXPECT_THAT(EopTable::FromRows({{57000, 1.5, 0, 0, false}}, "rows"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("UT1-UTC = 1.5 s")));
  EXPECT_THAT(EopTable::FromRows({{57000, 0.1, NAN, 0, false}}, "rows"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("polar motion")));
}

TEST(EopTable, RowsCoveringIncludeOneRowEitherSide) {
  const TaiTime a = Iso("2019-08-20T20:00:00");
  const TaiTime b = Iso("2019-08-20T20:05:00");
  const std::vector<EopRow> rows = C04().RowsCovering(a, b);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].mjd, 58715);
  EXPECT_EQ(rows[1].mjd, 58716);
  absl::StatusOr<EopTable> sub = EopTable::FromRows(rows, "session");
  ASSERT_THAT(sub, IsOk());
  EXPECT_NEAR(sub->At(a, EopOutsidePolicy::kError, nullptr)->ut1_minus_tai_s,
              C04().At(a, EopOutsidePolicy::kError, nullptr)->ut1_minus_tai_s, kSameArithmeticToleranceS);
}

TEST(EarthOrientationProvider, ConstantsOverrideTheTableAndNoneMeansZeroWithAWarning) {
  const TaiTime t = Iso("2019-08-20T20:00:00");
  Warnings warnings;
  const EarthOrientationProvider table_only(&C04(), {});
  const EarthOrientation from_table = *table_only.At(t, &warnings);
  EXPECT_TRUE(warnings.empty());
  const EarthOrientationProvider with_dut1(&C04(), {.ut1_minus_utc_s = 0.1});
  const EarthOrientation overridden = *with_dut1.At(t, &warnings);
  EXPECT_NEAR(overridden.ut1_minus_tai_s, 0.1 - 37, kSameArithmeticToleranceS);
  EXPECT_EQ(overridden.xp_rad, from_table.xp_rad);
  // Per-sample values win over constants.
  const EarthOrientation per_sample = *with_dut1.At(t, {.ut1_minus_utc_s = -0.2, .yp_arcsec = 0.5}, &warnings);
  EXPECT_NEAR(per_sample.ut1_minus_tai_s, -0.2 - 37, kSameArithmeticToleranceS);
  EXPECT_NEAR(per_sample.yp_rad, 0.5 * kArcsecToRad, kArcsecConversionToleranceRad);
  EXPECT_TRUE(warnings.empty());
  const EarthOrientationProvider nothing(nullptr, {});
  const EarthOrientation zero = *nothing.At(t, &warnings);
  EXPECT_NEAR(zero.ut1_minus_tai_s, -37, kSameArithmeticToleranceS);
  EXPECT_EQ(zero.xp_rad, 0);
  ASSERT_EQ(warnings.list().size(), 2u);
  EXPECT_THAT(warnings.list()[0], HasSubstr("UT1-UTC = 0 assumed"));
  EXPECT_THAT(warnings.list()[1], HasSubstr("xp = yp = 0 assumed"));
  // With UT1 - UTC given, only polar motion is reported missing.
  Warnings only_pm;
  ASSERT_THAT(EarthOrientationProvider(nullptr, {.ut1_minus_utc_s = 0.1}).At(t, &only_pm), IsOk());
  ASSERT_EQ(only_pm.list().size(), 1u);
  EXPECT_THAT(only_pm.list()[0], HasSubstr("no polar motion given"));
  EXPECT_THAT(nothing.At(t, {.ut1_minus_utc_s = NAN}, &warnings),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("dut1_s = nan")));
}

}  // namespace
}  // namespace starref
