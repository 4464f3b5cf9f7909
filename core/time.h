// time.h — time scales, exact instants and two-part Julian dates (design §3).
//
// Every sample time enters as int64 nanoseconds since the epoch of its session's scale and is
// converted, exactly, to one internal instant: TaiTime, nanoseconds since 1958-01-01T00:00:00 TAI.
// Leap seconds come from ERFA's table (eraDat); ERFA's "dubious year" status becomes a warning.
// Julian dates handed to ERFA stay in two parts (integer-and-a-half day + fraction) so no
// precision is lost before ERFA combines them.
#ifndef STARREF_CORE_TIME_H_
#define STARREF_CORE_TIME_H_

#include <compare>
#include <cstdint>
#include <string>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/instant.h"
#include "core/warnings.h"

namespace starref {

// The time scale of a session's sample times and the epoch of their nanosecond count:
//   kGps: since 1980-01-06T00:00:00 GPS (= TAI − 19 s);
//   kTai: since 1958-01-01T00:00:00 TAI;
//   kTt:  since 1958-01-01T00:00:00 TT (= TAI + 32.184 s);
//   kUtc: POSIX time (86400 s a day, leap seconds not counted; 23:59:60.x has no POSIX number).
enum class TimeScale { kGps, kTai, kUtc, kTt };

// "gps", "tai", "utc", "tt" (any case).
absl::StatusOr<TimeScale> ParseTimeScale(absl::string_view name);
absl::string_view TimeScaleName(TimeScale scale);  // lower case

inline constexpr int64_t kNanosPerSecond = 1'000'000'000;
inline constexpr int64_t kNanosPerDay = 86'400 * kNanosPerSecond;
inline constexpr int64_t kMjdTaiEpoch = 36204;    // 1958-01-01
inline constexpr int64_t kMjdPosixEpoch = 40587;  // 1970-01-01
inline constexpr int64_t kMjdGpsEpoch = 44244;    // 1980-01-06
inline constexpr int64_t kGpsMinusTaiNs = -19 * kNanosPerSecond;
inline constexpr int64_t kTtMinusTaiNs = 32'184'000'000;

// A two-part Julian date (jd1 + jd2 days) in a time scale named by the function producing it.
struct JulianDate {
  double jd1 = 0;
  double jd2 = 0;
  double Sum() const { return jd1 + jd2; }
};

// A UTC calendar day (MJD) and nanoseconds into it; ns_of_day reaches 86400e9 and beyond only
// inside a positive leap second (23:59:60.x).
struct UtcDayTime {
  int64_t mjd = 0;
  int64_t ns_of_day = 0;
};

// Converts `ns_since_epoch` of `scale` to TAI. UTC before 1972 (when UTC seconds were not SI
// seconds) is refused. Adds ERFA's dubious-year warning to `warnings` (may be null).
absl::StatusOr<TaiTime> ToTai(TimeScale scale, int64_t ns_since_epoch, Warnings* warnings);

// The inverse of ToTai. An instant inside a leap second has no POSIX time: OutOfRange.
absl::StatusOr<int64_t> FromTai(TimeScale scale, TaiTime t, Warnings* warnings);

// TAI − UTC in seconds for the UTC day `mjd` (integer since 1972). Dubious year → warning.
absl::StatusOr<double> TaiMinusUtcSeconds(int64_t mjd, Warnings* warnings);

// The UTC calendar reading of a TAI instant, and its inverse.
absl::StatusOr<UtcDayTime> UtcFromTai(TaiTime t, Warnings* warnings);
absl::StatusOr<TaiTime> TaiFromUtc(const UtcDayTime& utc, Warnings* warnings);

// Two-part Julian dates of an instant on the TAI, TT and UT1 scales. UT1 needs UT1 − TAI, which
// is continuous across leap seconds (UT1 − UTC jumps by 1 s there).
JulianDate TaiJulianDate(TaiTime t);
JulianDate TtJulianDate(TaiTime t);
JulianDate Ut1JulianDate(TaiTime t, double ut1_minus_tai_s);

// Parses ISO 8601 UTC "YYYY-MM-DDThh:mm:ss[.f…][Z]" (also with a space for T, or "+00:00"),
// accepting second 60 only in the last minute of a day that ends in a leap second.
absl::StatusOr<TaiTime> ParseIsoUtc(absl::string_view text, Warnings* warnings);

// The first year ERFA's leap-second table is not known to be valid for (eraDat's "dubious year":
// its release year + 5, 2027 for Debian's ERFA 2.0). Times after it are most likely misread.
int FirstDubiousYear();

// Parses a calendar epoch read on `scale` (CCSDS ASCII time codes A and B): "YYYY-MM-DDThh:mm:ss[.f…][Z]"
// or, by day of the year, "YYYY-DDDThh:mm:ss[.f…][Z]". A GPS, TAI or TT calendar counts that
// scale's own days (GPS = TAI − 19 s, TT = TAI + 32.184 s); second 60 exists only in UTC, in the
// last minute of a day that ends in a leap second. Fractions beyond 1 ns are rounded.
absl::StatusOr<TaiTime> ParseCalendarTime(TimeScale scale, absl::string_view text, Warnings* warnings);

// The calendar reading of `t` on `scale` with nanoseconds and no zone letter,
// e.g. "2016-12-31T23:59:60.250000000" (UTC) or "2017-01-01T00:00:36.250000000" (TAI).
std::string FormatCalendarTime(TimeScale scale, TaiTime t);

// Formats a TAI instant as ISO 8601 UTC with nanoseconds, e.g. "2016-12-31T23:59:60.250000000Z".
std::string FormatIsoUtc(TaiTime t);

// Parses a plain decimal number of seconds ("1299439818.5031", "-12", "+0.5") into exact
// nanoseconds, rounding half away from zero past the ninth decimal. No exponents.
absl::StatusOr<int64_t> ParseDecimalSeconds(absl::string_view text);

// True when `text` starts like an ISO 8601 date ("2016-12-31..."), not a decimal number.
bool LooksLikeIsoDate(absl::string_view text);

// Exact decimal text of a nanosecond count, e.g. 1250366418503100000 → "1250366418.503100000".
std::string FormatDecimalSeconds(int64_t ns);

// A sample time as written in a CSV file of `scale`: decimal seconds since the scale's epoch, or,
// for UTC, also an ISO 8601 string.
absl::StatusOr<TaiTime> ParseTimeText(TimeScale scale, absl::string_view text, Warnings* warnings);

// FailedPrecondition if a leap second falls between `a` and `b`: a UTC (POSIX) stream cannot be
// continued across one. The message recommends GPS or TAI time.
absl::Status CheckNoLeapSecondBetween(TaiTime a, TaiTime b);

}  // namespace starref

#endif  // STARREF_CORE_TIME_H_
