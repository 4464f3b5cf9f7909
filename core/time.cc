#include "core/time.h"

#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/status_macros.h"
#include "erfa.h"

namespace starref {
namespace {

constexpr int64_t kMjdFirstIntegerUtc = 41317;  // 1972-01-01: TAI − UTC is whole seconds from here.
constexpr double kMjdZeroJd = 2400000.5;

int64_t FloorDiv(int64_t a, int64_t b) {
  int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

struct CalendarDate {
  int year = 0, month = 0, day = 0;
};

}  // namespace

int FirstDubiousYear() {
  static const int year = [] {
    double dat = 0;
    int y = 2000;
    while (y < 2200 && eraDat(y, 1, 1, 0.0, &dat) != 1) ++y;
    return y;
  }();
  return year;
}

namespace {

// Instants are int64 nanoseconds from an epoch (1958 for TAI, 1970 or 1980 for the others):
// about ±292 years. Times are kept within ±90,000 days (≈246 years) so that moving between
// scales cannot overflow.
constexpr int64_t kMaxDaysFromEpoch = 90000;

absl::Status CheckRepresentable(int64_t ns) {
  if (ns > kMaxDaysFromEpoch * kNanosPerDay || ns < -kMaxDaysFromEpoch * kNanosPerDay) {
    return absl::OutOfRangeError(absl::StrFormat(
        "time %.0f s is more than %d days from its scale's epoch, outside the instants starref represents",
        static_cast<double>(ns) * 1e-9, kMaxDaysFromEpoch));
  }
  return absl::OkStatus();
}

CalendarDate CalendarFromMjd(int64_t mjd) {
  CalendarDate c;
  double fd = 0;
  eraJd2cal(kMjdZeroJd, static_cast<double>(mjd), &c.year, &c.month, &c.day, &fd);
  return c;
}

// Two-part JD of `ns` nanoseconds after 1958-01-01T00:00:00 of some scale, plus `extra_s`.
JulianDate JulianDateFromNs(int64_t ns, double extra_s) {
  const int64_t day = FloorDiv(ns, kNanosPerDay);
  const int64_t ns_of_day = ns - day * kNanosPerDay;
  return {kMjdZeroJd + static_cast<double>(kMjdTaiEpoch + day),
          (static_cast<double>(ns_of_day) * 1e-9 + extra_s) / 86400.0};
}

int64_t TaiNsAtUtcDayStart(int64_t mjd, double tai_minus_utc_s) {
  return (mjd - kMjdTaiEpoch) * kNanosPerDay + std::llround(tai_minus_utc_s * 1e9);
}

// Length of UTC day `mjd` in nanoseconds: 86400 s, or 86401 s when it ends in a leap second.
absl::StatusOr<int64_t> UtcDayLengthNs(int64_t mjd, Warnings* warnings) {
  ASSIGN_OR_RETURN(const double today, TaiMinusUtcSeconds(mjd, warnings));
  ASSIGN_OR_RETURN(const double tomorrow, TaiMinusUtcSeconds(mjd + 1, warnings));
  return kNanosPerDay + std::llround((tomorrow - today) * 1e9);
}

bool ConsumeDigits(absl::string_view& s, int count, int* value) {
  if (static_cast<int>(s.size()) < count) return false;
  int v = 0;
  for (int i = 0; i < count; ++i) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(s[i]))) return false;
    v = v * 10 + (s[i] - '0');
  }
  s.remove_prefix(count);
  *value = v;
  return true;
}

bool ConsumeChar(absl::string_view& s, char c) {
  if (s.empty() || s.front() != c) return false;
  s.remove_prefix(1);
  return true;
}

// Nanoseconds from a run of decimal fraction digits (after the point), rounded half up at 1 ns.
int64_t FractionToNanos(absl::string_view digits) {
  int64_t ns = 0;
  for (size_t i = 0; i < 9; ++i) {
    ns = ns * 10 + (i < digits.size() ? digits[i] - '0' : 0);
  }
  if (digits.size() > 9 && digits[9] >= '5') ++ns;
  return ns;
}

// "hh:mm:ss[.f…]" at the start of `s`, consumed; why it cannot be read, or nullopt.
std::optional<absl::string_view> ConsumeTimeOfDay(absl::string_view& s, int* hour, int* minute, int* second,
                                                  int64_t* fraction_ns) {
  if (!ConsumeDigits(s, 2, hour) || !ConsumeChar(s, ':') || !ConsumeDigits(s, 2, minute) || !ConsumeChar(s, ':') ||
      !ConsumeDigits(s, 2, second)) {
    return "cannot read the time of day";
  }
  *fraction_ns = 0;
  if (ConsumeChar(s, '.')) {
    size_t n = 0;
    while (n < s.size() && absl::ascii_isdigit(static_cast<unsigned char>(s[n]))) ++n;
    if (n == 0) return "no digits after the decimal point";
    *fraction_ns = FractionToNanos(s.substr(0, n));
    s.remove_prefix(n);
  }
  return std::nullopt;
}

}  // namespace

absl::StatusOr<TimeScale> ParseTimeScale(absl::string_view name) {
  const std::string lower = absl::AsciiStrToLower(name);
  if (lower == "gps") return TimeScale::kGps;
  if (lower == "tai") return TimeScale::kTai;
  if (lower == "utc") return TimeScale::kUtc;
  if (lower == "tt") return TimeScale::kTt;
  return absl::InvalidArgumentError(absl::StrFormat("time scale = \"%s\"; must be one of gps, tai, utc, tt", name));
}

absl::string_view TimeScaleName(TimeScale scale) {
  switch (scale) {
    case TimeScale::kGps: return "gps";
    case TimeScale::kTai: return "tai";
    case TimeScale::kUtc: return "utc";
    case TimeScale::kTt: return "tt";
  }
  return "unknown";
}

absl::StatusOr<double> TaiMinusUtcSeconds(int64_t mjd, Warnings* warnings) {
  if (mjd < kMjdFirstIntegerUtc) {
    const CalendarDate c = CalendarFromMjd(mjd);
    return absl::OutOfRangeError(
        absl::StrFormat("UTC date %04d-%02d-%02d is before 1972-01-01, when UTC seconds were not SI seconds; "
                        "give times in TAI or GPS",
                        c.year, c.month, c.day));
  }
  // Samples come in time order and most lookups are for the same day and the next (a day's
  // length): remember the last few days.
  struct Cached {
    int64_t mjd = INT64_MIN;
    double dat = 0;
    int status = 0;
  };
  thread_local std::array<Cached, 4> caches;
  Cached& cache = caches[static_cast<size_t>(mjd & 3)];
  if (cache.mjd != mjd) {
    const CalendarDate c = CalendarFromMjd(mjd);
    double dat = 0;
    const int status = eraDat(c.year, c.month, c.day, 0.0, &dat);
    if (status < 0) {
      return absl::InvalidArgumentError(
          absl::StrFormat("eraDat(%04d-%02d-%02d) failed with status %d", c.year, c.month, c.day, status));
    }
    cache = {mjd, dat, status};
  }
  if (cache.status == 1 && warnings != nullptr) {
    warnings->Add(
        absl::StrFormat("ERFA's leap-second table is not known to be valid from %d on (eraDat: dubious year); "
                        "TAI-UTC = %.0f s assumed there, so a leap second announced after this ERFA release "
                        "would be missing from UTC conversions",
                        FirstDubiousYear(), cache.dat));
  }
  return cache.dat;
}

absl::StatusOr<TaiTime> TaiFromUtc(const UtcDayTime& utc, Warnings* warnings) {
  if (utc.mjd - kMjdTaiEpoch > kMaxDaysFromEpoch || kMjdTaiEpoch - utc.mjd > kMaxDaysFromEpoch) {
    const CalendarDate c = CalendarFromMjd(utc.mjd);
    return absl::OutOfRangeError(absl::StrFormat(
        "UTC date %04d-%02d-%02d is more than %d days from 1958-01-01, outside the instants starref represents", c.year,
        c.month, c.day, kMaxDaysFromEpoch));
  }
  ASSIGN_OR_RETURN(const double dat, TaiMinusUtcSeconds(utc.mjd, warnings));
  ASSIGN_OR_RETURN(const int64_t day_length, UtcDayLengthNs(utc.mjd, warnings));
  if (utc.ns_of_day < 0 || utc.ns_of_day >= day_length) {
    const CalendarDate c = CalendarFromMjd(utc.mjd);
    return absl::InvalidArgumentError(
        absl::StrFormat("UTC time of day %.9f s on %04d-%02d-%02d; that day has %d seconds", utc.ns_of_day * 1e-9,
                        c.year, c.month, c.day, static_cast<int>(day_length / kNanosPerSecond)));
  }
  return TaiTime{TaiNsAtUtcDayStart(utc.mjd, dat) + utc.ns_of_day};
}

absl::StatusOr<UtcDayTime> UtcFromTai(TaiTime t, Warnings* warnings) {
  // First guess: the TAI calendar day, then step at most one day either way.
  int64_t mjd = kMjdTaiEpoch + FloorDiv(t.ns, kNanosPerDay);
  for (int step = 0; step < 3; ++step) {
    ASSIGN_OR_RETURN(const double dat, TaiMinusUtcSeconds(mjd, warnings));
    ASSIGN_OR_RETURN(const int64_t day_length, UtcDayLengthNs(mjd, warnings));
    const int64_t ns_of_day = t.ns - TaiNsAtUtcDayStart(mjd, dat);
    if (ns_of_day < 0) {
      --mjd;
    } else if (ns_of_day >= day_length) {
      ++mjd;
    } else {
      return UtcDayTime{mjd, ns_of_day};
    }
  }
  return absl::InternalError("UtcFromTai did not converge");
}

absl::StatusOr<TaiTime> ToTai(TimeScale scale, int64_t ns, Warnings* warnings) {
  RETURN_IF_ERROR(CheckRepresentable(ns));
  switch (scale) {
    case TimeScale::kTai: return TaiTime{ns};
    case TimeScale::kGps: return TaiTime{ns + (kMjdGpsEpoch - kMjdTaiEpoch) * kNanosPerDay - kGpsMinusTaiNs};
    case TimeScale::kTt: return TaiTime{ns - kTtMinusTaiNs};
    case TimeScale::kUtc: {
      const int64_t day = FloorDiv(ns, kNanosPerDay);
      return TaiFromUtc({kMjdPosixEpoch + day, ns - day * kNanosPerDay}, warnings);
    }
  }
  return absl::InvalidArgumentError("unknown time scale");
}

absl::StatusOr<int64_t> FromTai(TimeScale scale, TaiTime t, Warnings* warnings) {
  RETURN_IF_ERROR(CheckRepresentable(t.ns));
  switch (scale) {
    case TimeScale::kTai: return t.ns;
    case TimeScale::kGps: return t.ns - (kMjdGpsEpoch - kMjdTaiEpoch) * kNanosPerDay + kGpsMinusTaiNs;
    case TimeScale::kTt: return t.ns + kTtMinusTaiNs;
    case TimeScale::kUtc: {
      ASSIGN_OR_RETURN(const UtcDayTime utc, UtcFromTai(t, warnings));
      if (utc.ns_of_day >= kNanosPerDay) {
        return absl::OutOfRangeError(
            absl::StrFormat("%s is inside a leap second and has no POSIX time; use GPS or TAI time", FormatIsoUtc(t)));
      }
      return (utc.mjd - kMjdPosixEpoch) * kNanosPerDay + utc.ns_of_day;
    }
  }
  return absl::InvalidArgumentError("unknown time scale");
}

JulianDate TaiJulianDate(TaiTime t) { return JulianDateFromNs(t.ns, 0.0); }

JulianDate TtJulianDate(TaiTime t) { return JulianDateFromNs(t.ns + kTtMinusTaiNs, 0.0); }

JulianDate Ut1JulianDate(TaiTime t, double ut1_minus_tai_s) { return JulianDateFromNs(t.ns, ut1_minus_tai_s); }

absl::StatusOr<TaiTime> ParseIsoUtc(absl::string_view text, Warnings* warnings) {
  const auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(
        absl::StrFormat("time = \"%s\"; %s (expected ISO 8601 UTC, YYYY-MM-DDThh:mm:ss[.fff][Z])", Excerpt(text), why));
  };
  absl::string_view s = absl::StripAsciiWhitespace(text);
  int year, month, day, hour, minute, second;
  if (!ConsumeDigits(s, 4, &year) || !ConsumeChar(s, '-') || !ConsumeDigits(s, 2, &month) || !ConsumeChar(s, '-') ||
      !ConsumeDigits(s, 2, &day)) {
    return bad("cannot read the date");
  }
  if (!(ConsumeChar(s, 'T') || ConsumeChar(s, 't') || ConsumeChar(s, ' '))) {
    return bad("no 'T' between date and time");
  }
  int64_t fraction_ns = 0;
  if (const std::optional<absl::string_view> why = ConsumeTimeOfDay(s, &hour, &minute, &second, &fraction_ns)) {
    return bad(*why);
  }
  if (!(s.empty() || s == "Z" || s == "z" || s == "+00:00" || s == "+0000")) {
    return bad("only UTC (a trailing 'Z' or nothing) is accepted");
  }
  double djm0 = 0, djm = 0;
  if (eraCal2jd(year, month, day, &djm0, &djm) != 0) return bad("no such calendar date");
  if (hour > 23 || minute > 59 || second > 60) return bad("time of day out of range");
  const int64_t mjd = static_cast<int64_t>(djm);
  ASSIGN_OR_RETURN(const int64_t day_length, UtcDayLengthNs(mjd, warnings));
  if (second == 60 && !(hour == 23 && minute == 59 && day_length > kNanosPerDay)) {
    return bad("second 60 exists only in the last minute of a day that ends in a leap second");
  }
  const int64_t ns_of_day = ((hour * 60 + minute) * 60 + second) * kNanosPerSecond + fraction_ns;
  if (ns_of_day >= day_length) return bad("time of day past the end of the day");
  return TaiFromUtc({mjd, ns_of_day}, warnings);
}

namespace {

// Nanoseconds from 1958-01-01T00:00:00 of `scale`'s own calendar to the instant `t` (not UTC).
int64_t UniformCalendarOffsetNs(TimeScale scale) {
  switch (scale) {
    case TimeScale::kGps: return kGpsMinusTaiNs;
    case TimeScale::kTt: return kTtMinusTaiNs;
    default: return 0;
  }
}

}  // namespace

absl::StatusOr<TaiTime> ParseCalendarTime(TimeScale scale, absl::string_view text, Warnings* warnings) {
  const auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "epoch \"%s\"; %s (expected YYYY-MM-DDThh:mm:ss[.d][Z] or YYYY-DDDThh:mm:ss[.d][Z])", Excerpt(text), why));
  };
  absl::string_view s = absl::StripAsciiWhitespace(text);
  int year, month = 1, day = 1, day_of_year = 0, hour, minute, second;
  if (!ConsumeDigits(s, 4, &year) || !ConsumeChar(s, '-')) return bad("cannot read the year");
  // "DDD" has a digit where "MM-DD" has its '-'.
  const bool by_day_of_year = s.size() > 2 && absl::ascii_isdigit(static_cast<unsigned char>(s[2]));
  if (by_day_of_year) {
    if (!ConsumeDigits(s, 3, &day_of_year)) return bad("cannot read the day of the year");
  } else if (!ConsumeDigits(s, 2, &month) || !ConsumeChar(s, '-') || !ConsumeDigits(s, 2, &day)) {
    return bad("cannot read the date");
  }
  if (!(ConsumeChar(s, 'T') || ConsumeChar(s, 't'))) return bad("no 'T' between date and time");
  int64_t fraction_ns = 0;
  if (const std::optional<absl::string_view> why = ConsumeTimeOfDay(s, &hour, &minute, &second, &fraction_ns)) {
    return bad(*why);
  }
  if (!(s.empty() || s == "Z" || s == "z")) return bad("unexpected text after the time");
  double djm0 = 0, djm = 0;
  if (eraCal2jd(year, month, day, &djm0, &djm) != 0) return bad("no such calendar date");
  int64_t mjd = static_cast<int64_t>(djm);
  if (by_day_of_year) {
    double next0 = 0, next = 0;
    eraCal2jd(year + 1, 1, 1, &next0, &next);
    if (day_of_year < 1 || mjd + day_of_year - 1 >= static_cast<int64_t>(next)) return bad("no such day of the year");
    mjd += day_of_year - 1;
  }
  if (hour > 23 || minute > 59 || second > 60) return bad("time of day out of range");
  const int64_t ns_of_day = ((hour * 60 + minute) * 60 + second) * kNanosPerSecond + fraction_ns;
  if (scale == TimeScale::kUtc) {
    ASSIGN_OR_RETURN(const int64_t day_length, UtcDayLengthNs(mjd, warnings));
    if (second == 60 && !(hour == 23 && minute == 59 && day_length > kNanosPerDay)) {
      return bad("second 60 exists only in the last minute of a UTC day that ends in a leap second");
    }
    if (ns_of_day >= day_length) return bad("time of day past the end of the day");
    return TaiFromUtc({mjd, ns_of_day}, warnings);
  }
  if (second == 60) {
    return bad(absl::StrFormat("second 60 exists only in UTC, and this epoch is %s", TimeScaleName(scale)));
  }
  if (mjd - kMjdTaiEpoch > kMaxDaysFromEpoch || kMjdTaiEpoch - mjd > kMaxDaysFromEpoch) {
    return bad("too far from 1958 for the instants starref represents");
  }
  return TaiTime{(mjd - kMjdTaiEpoch) * kNanosPerDay + ns_of_day - UniformCalendarOffsetNs(scale)};
}

std::string FormatCalendarTime(TimeScale scale, TaiTime t) {
  int64_t mjd = 0, ns_of_day = 0;
  if (scale == TimeScale::kUtc) {
    absl::StatusOr<UtcDayTime> utc = UtcFromTai(t, nullptr);
    if (!utc.ok()) return absl::StrFormat("TAI+%.9fs", t.ns * 1e-9);
    mjd = utc->mjd;
    ns_of_day = utc->ns_of_day;
  } else {
    const int64_t ns = t.ns + UniformCalendarOffsetNs(scale);
    const int64_t day = FloorDiv(ns, kNanosPerDay);
    mjd = kMjdTaiEpoch + day;
    ns_of_day = ns - day * kNanosPerDay;
  }
  const CalendarDate c = CalendarFromMjd(mjd);
  int64_t rest = ns_of_day;
  const int64_t hour = std::min<int64_t>(rest / (3600 * kNanosPerSecond), 23);
  rest -= hour * 3600 * kNanosPerSecond;
  const int64_t minute = std::min<int64_t>(rest / (60 * kNanosPerSecond), 59);
  rest -= minute * 60 * kNanosPerSecond;
  return absl::StrFormat("%04d-%02d-%02dT%02d:%02d:%02d.%09d", c.year, c.month, c.day, hour, minute,
                         rest / kNanosPerSecond, rest % kNanosPerSecond);
}

std::string FormatIsoUtc(TaiTime t) {
  std::string text = FormatCalendarTime(TimeScale::kUtc, t);
  if (!absl::StartsWith(text, "TAI+")) text.push_back('Z');
  return text;
}

absl::StatusOr<int64_t> ParseDecimalSeconds(absl::string_view text) {
  const auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrFormat("time = \"%s\"; %s", Excerpt(text), why));
  };
  absl::string_view s = absl::StripAsciiWhitespace(text);
  bool negative = false;
  if (!s.empty() && (s.front() == '-' || s.front() == '+')) {
    negative = s.front() == '-';
    s.remove_prefix(1);
  }
  size_t n = 0;
  while (n < s.size() && absl::ascii_isdigit(static_cast<unsigned char>(s[n]))) ++n;
  absl::string_view whole = s.substr(0, n);
  s.remove_prefix(n);
  absl::string_view fraction;
  if (!s.empty() && s.front() == '.') {
    s.remove_prefix(1);
    size_t m = 0;
    while (m < s.size() && absl::ascii_isdigit(static_cast<unsigned char>(s[m]))) ++m;
    fraction = s.substr(0, m);
    s.remove_prefix(m);
  }
  if (!s.empty()) return bad("not a plain decimal number of seconds");
  if (whole.empty() && fraction.empty()) return bad("not a number");
  constexpr int64_t kMaxWholeSeconds = std::numeric_limits<int64_t>::max() / kNanosPerSecond - 1;
  int64_t seconds = 0;
  for (char c : whole) {
    seconds = seconds * 10 + (c - '0');
    if (seconds > kMaxWholeSeconds) return bad("out of range of int64 nanoseconds");
  }
  const int64_t ns = seconds * kNanosPerSecond + FractionToNanos(fraction);
  return negative ? -ns : ns;
}

std::string FormatDecimalSeconds(int64_t ns) {
  const bool negative = ns < 0;
  const uint64_t magnitude = negative ? -static_cast<uint64_t>(ns) : static_cast<uint64_t>(ns);
  return absl::StrFormat("%s%d.%09d", negative ? "-" : "", magnitude / kNanosPerSecond, magnitude % kNanosPerSecond);
}

bool LooksLikeIsoDate(absl::string_view text) {
  // An ISO date has a '-' after four digits; a plain decimal number never does.
  const absl::string_view s = absl::StripAsciiWhitespace(text);
  return s.size() > 4 && s[4] == '-';
}

absl::StatusOr<TaiTime> ParseTimeText(TimeScale scale, absl::string_view text, Warnings* warnings) {
  const absl::string_view s = absl::StripAsciiWhitespace(text);
  if (LooksLikeIsoDate(s)) {
    if (scale != TimeScale::kUtc) {
      return absl::InvalidArgumentError(
          absl::StrFormat("time = \"%s\"; ISO 8601 strings are UTC, but the time scale is %s: give decimal "
                          "seconds since the %s epoch",
                          Excerpt(text), TimeScaleName(scale), TimeScaleName(scale)));
    }
    return ParseIsoUtc(s, warnings);
  }
  ASSIGN_OR_RETURN(const int64_t ns, ParseDecimalSeconds(s));
  return ToTai(scale, ns, warnings);
}

absl::Status CheckNoLeapSecondBetween(TaiTime a, TaiTime b) {
  ASSIGN_OR_RETURN(const UtcDayTime ua, UtcFromTai(a, nullptr));
  ASSIGN_OR_RETURN(const UtcDayTime ub, UtcFromTai(b, nullptr));
  ASSIGN_OR_RETURN(const double dat_a, TaiMinusUtcSeconds(ua.mjd, nullptr));
  ASSIGN_OR_RETURN(const double dat_b, TaiMinusUtcSeconds(ub.mjd, nullptr));
  const bool a_inside = ua.ns_of_day >= kNanosPerDay;
  const bool b_inside = ub.ns_of_day >= kNanosPerDay;
  if (dat_a == dat_b && !a_inside && !b_inside) return absl::OkStatus();
  return absl::FailedPreconditionError(
      absl::StrFormat("UTC times %s and %s lie on two sides of a leap second, which POSIX UTC time cannot "
                      "represent; give the stream's times in GPS or TAI",
                      FormatIsoUtc(a), FormatIsoUtc(b)));
}

}  // namespace starref
