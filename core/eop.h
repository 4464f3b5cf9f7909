// eop.h — Earth orientation parameters: UT1 − UTC and polar motion (design §3).
//
// An EopTable holds daily IERS values, read from an IERS 14 C04 file (eopc04_IAU2000.62-now) or an
// IERS finals2000A file, or built from rows carried in a session's configuration. It interpolates
// linearly in time between rows; UT1 is interpolated as UT1 − TAI, which is continuous across a
// leap second where UT1 − UTC jumps by one second. Rows before 1972 (no integer TAI − UTC) are
// skipped.
//
// EarthOrientationProvider chooses, per parameter, what a session said: constants (--dut1, --xp,
// --yp) override the table; with neither, UT1 − UTC = 0 and no polar motion, with a warning
// (0.9 s of UT1 error is a 13.5″ yaw error).
#ifndef STARREF_CORE_EOP_H_
#define STARREF_CORE_EOP_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>
#include "absl/strings/string_view.h"

#include "absl/status/statusor.h"
#include "core/time.h"
#include "core/warnings.h"

namespace starref {

// One daily row at 0h UTC of `mjd`.
struct EopRow {
  int64_t mjd = 0;
  double ut1_minus_utc_s = 0;
  double xp_arcsec = 0;  // IERS sign convention, as eraPom00 takes it
  double yp_arcsec = 0;
  bool predicted = false;  // finals2000A 'P' flag on UT1 or polar motion
};

// Earth orientation at one instant.
struct EarthOrientation {
  double ut1_minus_tai_s = 0;
  double xp_rad = 0;
  double yp_rad = 0;
};

// What to do for an instant outside the table.
enum class EopOutsidePolicy {
  kNearestWithWarning,  // hold the first/last row's UT1 − TAI and polar motion, and warn
  kError,               // OutOfRange naming the instant and the table's span
};

absl::StatusOr<EopOutsidePolicy> ParseEopOutsidePolicy(absl::string_view name);  // nearest|error

class EopTable {
 public:
  // Reads an IERS 14 C04 or finals2000A text, told apart by content. `source` names the file
  // in messages ("eopc04.txt:120: ...").
  static absl::StatusOr<EopTable> Parse(absl::string_view text, absl::string_view source);
  static absl::StatusOr<EopTable> ParseC04(absl::string_view text, absl::string_view source);
  static absl::StatusOr<EopTable> ParseFinals2000A(absl::string_view text, absl::string_view source);
  // Rows in increasing MJD order, at least two (or one, which then holds everywhere).
  static absl::StatusOr<EopTable> FromRows(std::vector<EopRow> rows, absl::string_view source);

  // Interpolated values at `t`. Warns (once) when predicted rows are used.
  absl::StatusOr<EarthOrientation> At(TaiTime t, EopOutsidePolicy policy, Warnings* warnings) const;

  // The rows needed to interpolate anywhere in [begin, end]: one before and one after.
  std::vector<EopRow> RowsCovering(TaiTime begin, TaiTime end) const;

  const std::vector<EopRow>& rows() const { return rows_; }
  const std::string& source() const { return source_; }

 private:
  struct Node {
    int64_t tai_ns;  // 0h UTC of the row's day, on the TAI scale
    double ut1_minus_tai_s;
    double xp_rad;
    double yp_rad;
    bool predicted;
  };
  EopTable() = default;

  std::string source_;
  std::vector<EopRow> rows_;
  std::vector<Node> nodes_;
};

// Constant Earth orientation given for a session; each parameter may be absent.
struct EopConstants {
  std::optional<double> ut1_minus_utc_s;  // UT1 − UTC
  std::optional<double> xp_arcsec;
  std::optional<double> yp_arcsec;
};

// UT1 − TAI for a UT1 − UTC value that holds at instant t (the UTC day's TAI − UTC is used,
// as eraUtcut1 does, so an instant inside a leap second takes the day's value before it).
absl::StatusOr<double> Ut1MinusTai(TaiTime t, double ut1_minus_utc_s, Warnings* warnings);

// Where Earth orientation comes from, in words for a report's provenance: "the table F (MJD a
// to b)" (`table_words` instead of "the table F" when given), the constants that override it, or
// "none (UT1 - UTC = 0, no polar motion)".
std::string EarthOrientationSourceText(const EopTable* table, const EopConstants& constants,
                                       absl::string_view table_words = "");

class EarthOrientationProvider {
 public:
  // `table` may be null and must outlive the provider.
  EarthOrientationProvider(const EopTable* table, EopConstants constants,
                           EopOutsidePolicy policy = EopOutsidePolicy::kNearestWithWarning);

  absl::StatusOr<EarthOrientation> At(TaiTime t, Warnings* warnings) const;

  // The same, with per-sample values (NaN = absent) taking precedence over everything.
  absl::StatusOr<EarthOrientation> At(TaiTime t, const EopConstants& per_sample, Warnings* warnings) const;

  const EopTable* table() const { return table_; }  // may be null
  const EopConstants& constants() const { return constants_; }

 private:
  const EopTable* table_;
  EopConstants constants_;
  EopOutsidePolicy policy_;
};

}  // namespace starref

#endif  // STARREF_CORE_EOP_H_
