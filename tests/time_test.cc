// Tests of core/time against ERFA's own UTC path (eraDtf2d → eraUtctai → eraTaitt / eraUtcut1),
// across leap seconds, and of the exact text parsers.
#include "core/time.h"

#include "erfa.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

// ERFA's UTC path goes through a two-part quasi-JD, which rounds to ~20 µs inside a day; TaiTime is
// exact to 1 ns, so the difference is ERFA's rounding.
constexpr double kErfaQuasiJdToleranceS = 2e-5;

// ERFA's TT for a UTC calendar reading (the independent path).
JulianDate ErfaTt(int y, int mo, int d, int h, int mi, double s) {
  double u1, u2, a1, a2, t1, t2;
  EXPECT_GE(eraDtf2d("UTC", y, mo, d, h, mi, s, &u1, &u2), 0);
  EXPECT_GE(eraUtctai(u1, u2, &a1, &a2), 0);
  EXPECT_EQ(eraTaitt(a1, a2, &t1, &t2), 0);
  return {t1, t2};
}

double DiffSeconds(const JulianDate& a, const JulianDate& b) { return ((a.jd1 - b.jd1) + (a.jd2 - b.jd2)) * 86400.0; }

TEST(ParseIsoUtc, AgreesWithErfaIncludingInsideLeapSeconds) {
  struct Case {
    const char* iso;
    int y, mo, d, h, mi;
    double s;
  };
  for (const Case& c : std::vector<Case>{
           {"2000-01-01T12:00:00", 2000, 1, 1, 12, 0, 0.0},
           {"2016-12-31T23:59:59.750Z", 2016, 12, 31, 23, 59, 59.75},
           {"2016-12-31T23:59:60.250", 2016, 12, 31, 23, 59, 60.25},
           {"2016-12-31T23:59:60.999999999Z", 2016, 12, 31, 23, 59, 60.999999999},
           {"2017-01-01T00:00:00.500", 2017, 1, 1, 0, 0, 0.5},
           {"2015-06-30T23:59:60.5", 2015, 6, 30, 23, 59, 60.5},
           {"1972-01-01T00:00:00", 1972, 1, 1, 0, 0, 0.0},
           {"2019-08-20 20:00:00.0031", 2019, 8, 20, 20, 0, 0.0031},
       }) {
    SCOPED_TRACE(c.iso);
    absl::StatusOr<TaiTime> t = ParseIsoUtc(c.iso, nullptr);
    ASSERT_THAT(t, IsOk());
    // ERFA's two-part quasi-JD rounds to ~20 µs inside a day; ours is exact to 1 ns.
    EXPECT_NEAR(DiffSeconds(TtJulianDate(*t), ErfaTt(c.y, c.mo, c.d, c.h, c.mi, c.s)), 0, kErfaQuasiJdToleranceS);
  }
}

TEST(ParseIsoUtc, CountsTheLeapSecondExactly) {
  const auto tai = [](const char* iso) { return ParseIsoUtc(iso, nullptr)->ns; };
  EXPECT_EQ(tai("2016-12-31T23:59:60.250") - tai("2016-12-31T23:59:59.250"), kNanosPerSecond);
  EXPECT_EQ(tai("2017-01-01T00:00:00.250") - tai("2016-12-31T23:59:60.250"), kNanosPerSecond);
  // TAI − UTC is 36 s before and 37 s after (IERS Bulletin C 52).
  EXPECT_EQ(tai("2016-12-31T00:00:00") - (57753 - kMjdTaiEpoch) * kNanosPerDay, 36 * kNanosPerSecond);
  EXPECT_EQ(tai("2017-01-01T00:00:00") - (57754 - kMjdTaiEpoch) * kNanosPerDay, 37 * kNanosPerSecond);
  EXPECT_EQ(FormatIsoUtc(TaiTime{tai("2016-12-31T23:59:60.25")}), "2016-12-31T23:59:60.250000000Z");
}

TEST(ParseIsoUtc, RefusesMalformedAndImpossibleTimes) {
  const auto code = absl::StatusCode::kInvalidArgument;
  EXPECT_THAT(ParseIsoUtc("2016-12-30T23:59:60", nullptr), StatusIs(code, HasSubstr("second 60 exists only")));
  EXPECT_THAT(ParseIsoUtc("2016-12-31T23:58:60", nullptr), StatusIs(code, HasSubstr("second 60")));
  EXPECT_THAT(ParseIsoUtc("2016-02-30T00:00:00", nullptr), StatusIs(code, HasSubstr("no such calendar date")));
  EXPECT_THAT(ParseIsoUtc("2016-12-31T24:00:00", nullptr), StatusIs(code, HasSubstr("out of range")));
  EXPECT_THAT(ParseIsoUtc("2016-12-31", nullptr), StatusIs(code, HasSubstr("no 'T'")));
  EXPECT_THAT(ParseIsoUtc("yesterday", nullptr), StatusIs(code, HasSubstr("\"yesterday\"")));
  EXPECT_THAT(ParseIsoUtc("2016-12-31T12:00:00+02:00", nullptr), StatusIs(code, HasSubstr("only UTC")));
  EXPECT_THAT(ParseIsoUtc("1969-07-20T20:17:40", nullptr),
              StatusIs(absl::StatusCode::kOutOfRange, HasSubstr("before 1972")));
}

TEST(ToTai, ScalesAndEpochsAreExact) {
  // GPS week 0 began 1980-01-06T00:00:00 UTC, when TAI − UTC = 19 s = TAI − GPS.
  absl::StatusOr<TaiTime> gps0 = ToTai(TimeScale::kGps, 0, nullptr);
  ASSERT_THAT(gps0, IsOk());
  EXPECT_EQ(FormatIsoUtc(*gps0), "1980-01-06T00:00:00.000000000Z");
  EXPECT_EQ(ToTai(TimeScale::kTt, kTtMinusTaiNs, nullptr)->ns, 0);
  EXPECT_EQ(ToTai(TimeScale::kTai, 123, nullptr)->ns, 123);
  // POSIX 1483228800 is 2017-01-01T00:00:00Z, just after the leap second.
  EXPECT_EQ(FormatIsoUtc(*ToTai(TimeScale::kUtc, 1483228800 * kNanosPerSecond, nullptr)),
            "2017-01-01T00:00:00.000000000Z");
  EXPECT_EQ(FormatIsoUtc(*ToTai(TimeScale::kUtc, 1483228799'500'000'000, nullptr)), "2016-12-31T23:59:59.500000000Z");
  // The reference flights: GPS 1250366418.5031 s is 2019-08-20T20:00:00.5031 UTC (GPS − UTC = 18 s).
  EXPECT_EQ(FormatIsoUtc(*ToTai(TimeScale::kGps, 1250366418'503'100'000, nullptr)), "2019-08-20T20:00:00.503100000Z");
}

TEST(FromTai, InvertsToTaiAndRefusesPosixInsideALeapSecond) {
  for (TimeScale scale : {TimeScale::kGps, TimeScale::kTai, TimeScale::kUtc, TimeScale::kTt}) {
    for (int64_t ns :
         {int64_t{1483228799'000'000'000}, int64_t{1483228800'000'000'001}, int64_t{1'250'366'418'503'100'000}}) {
      absl::StatusOr<TaiTime> t = ToTai(scale, ns, nullptr);
      ASSERT_THAT(t, IsOk());
      EXPECT_EQ(*FromTai(scale, *t, nullptr), ns) << TimeScaleName(scale);
    }
  }
  const TaiTime inside = *ParseIsoUtc("2016-12-31T23:59:60.5", nullptr);
  EXPECT_THAT(FromTai(TimeScale::kUtc, inside, nullptr),
              StatusIs(absl::StatusCode::kOutOfRange, HasSubstr("inside a leap second")));
  EXPECT_THAT(FromTai(TimeScale::kGps, inside, nullptr), IsOk());
}

TEST(Ut1JulianDate, AgreesWithEraUtcut1AcrossTheLeapSecond) {
  // UT1 − UTC jumps from −0.41 s to +0.59 s at the 2016 leap second; UT1 itself is continuous.
  struct Case {
    const char* iso;
    int h, mi;
    double s, dut1;
    int y, mo, d;
  };
  for (const Case& c : std::vector<Case>{{"2016-12-31T23:59:59.5", 23, 59, 59.5, -0.4087, 2016, 12, 31},
                                         {"2016-12-31T23:59:60.25", 23, 59, 60.25, -0.4087, 2016, 12, 31},
                                         {"2017-01-01T00:00:00.5", 0, 0, 0.5, 0.5913, 2017, 1, 1}}) {
    SCOPED_TRACE(c.iso);
    const TaiTime t = *ParseIsoUtc(c.iso, nullptr);
    absl::StatusOr<UtcDayTime> utc = UtcFromTai(t, nullptr);
    ASSERT_THAT(utc, IsOk());
    const double dat = *TaiMinusUtcSeconds(utc->mjd, nullptr);
    const JulianDate ours = Ut1JulianDate(t, c.dut1 - dat);
    double u1, u2, ut1, ut2;
    ASSERT_GE(eraDtf2d("UTC", c.y, c.mo, c.d, c.h, c.mi, c.s, &u1, &u2), 0);
    ASSERT_GE(eraUtcut1(u1, u2, c.dut1, &ut1, &ut2), 0);
    EXPECT_NEAR(DiffSeconds(ours, {ut1, ut2}), 0, kErfaQuasiJdToleranceS);
  }
}

TEST(TaiMinusUtc, WarnsForDubiousYearsInsteadOfFailing) {
  Warnings warnings;
  absl::StatusOr<TaiTime> t = ParseIsoUtc("2020-06-01T00:00:00", &warnings);
  ASSERT_THAT(t, IsOk());
  EXPECT_TRUE(warnings.empty());
  // ERFA 2.0 (Debian 12) calls every year from 2027 on "dubious".
  int iy = 2035;
  double dat = 0;
  ASSERT_EQ(eraDat(iy, 1, 1, 0.0, &dat), 1);
  t = ParseIsoUtc("2035-01-01T00:00:00", &warnings);
  ASSERT_THAT(t, IsOk());
  ASSERT_EQ(warnings.list().size(), 1u);
  EXPECT_THAT(warnings.list()[0], HasSubstr("not known to be valid from 2027 on"));
  // Every later year gives the same warning, once.
  ASSERT_THAT(ParseIsoUtc("2036-01-01T00:00:00", &warnings), IsOk());
  EXPECT_EQ(warnings.list().size(), 1u);
  EXPECT_EQ(t->ns - (64328 - kMjdTaiEpoch) * kNanosPerDay, 37 * kNanosPerSecond);
}

TEST(ParseDecimalSeconds, IsExactToTheNanosecond) {
  EXPECT_EQ(*ParseDecimalSeconds("1299439818.5031"), 1299439818'503'100'000);
  EXPECT_EQ(*ParseDecimalSeconds("-0.5"), -500'000'000);
  EXPECT_EQ(*ParseDecimalSeconds("+12"), 12'000'000'000);
  EXPECT_EQ(*ParseDecimalSeconds(".25"), 250'000'000);
  EXPECT_EQ(*ParseDecimalSeconds("12.3456789015"), 12'345'678'902);  // rounds at 1 ns
  EXPECT_EQ(*ParseDecimalSeconds(" 7.000000000499 "), 7'000'000'000);
  for (const char* bad : {"", "abc", "1e9", "nan", "inf", "1.2.3", "--1", "12 s"}) {
    EXPECT_THAT(ParseDecimalSeconds(bad), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("time"))) << bad;
  }
  EXPECT_THAT(ParseDecimalSeconds("99999999999999999999"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("out of range")));
}

TEST(ParseTimeText, AcceptsIsoOnlyForUtc) {
  EXPECT_THAT(ParseTimeText(TimeScale::kUtc, "2016-12-31T23:59:60.5Z", nullptr), IsOk());
  EXPECT_THAT(ParseTimeText(TimeScale::kGps, "2016-12-31T23:59:60.5Z", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("ISO 8601 strings are UTC")));
  EXPECT_EQ(ParseTimeText(TimeScale::kGps, "0", nullptr)->ns,
            (kMjdGpsEpoch - kMjdTaiEpoch) * kNanosPerDay + 19 * kNanosPerSecond);
}

TEST(CheckNoLeapSecondBetween, RefusesAUtcStreamAcrossALeapSecond) {
  const TaiTime before = *ParseIsoUtc("2016-12-31T23:59:59", nullptr);
  const TaiTime after = *ParseIsoUtc("2017-01-01T00:00:01", nullptr);
  const TaiTime earlier = *ParseIsoUtc("2016-12-31T12:00:00", nullptr);
  EXPECT_THAT(CheckNoLeapSecondBetween(earlier, before), IsOk());
  EXPECT_THAT(CheckNoLeapSecondBetween(before, after),
              StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("GPS or TAI")));
}

TEST(ParseTimeScale, KnowsTheFourScales) {
  EXPECT_EQ(*ParseTimeScale("GPS"), TimeScale::kGps);
  EXPECT_EQ(*ParseTimeScale("tt"), TimeScale::kTt);
  EXPECT_THAT(ParseTimeScale("tcb"), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("\"tcb\"")));
}

}  // namespace
}  // namespace starref
