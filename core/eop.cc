#include "core/eop.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/checks.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "erfa.h"

namespace starref {
namespace {

constexpr int64_t kMjdFirstIntegerUtc = 41317;  // 1972-01-01

absl::Status LineError(absl::string_view source, int line, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrFormat("%s:%d: %s", source, line, what));
}

// A fixed-width field of a finals2000A line (1-based first column, width), blank → nullopt.
std::optional<double> FixedField(absl::string_view line, size_t first_col, size_t width, bool* malformed) {
  if (line.size() < first_col) return std::nullopt;
  absl::string_view f = absl::StripAsciiWhitespace(line.substr(first_col - 1, width));
  if (f.empty()) return std::nullopt;
  double v = 0;
  if (!absl::SimpleAtod(f, &v) || !std::isfinite(v)) {
    *malformed = true;
    return std::nullopt;
  }
  return v;
}

}  // namespace

std::string EarthOrientationSourceText(const EopTable* table, const EopConstants& constants,
                                       absl::string_view table_words) {
  std::vector<std::string> parts;
  if (table != nullptr && !table->rows().empty()) {
    parts.push_back(absl::StrFormat("%s (MJD %d to %d)",
                                    table_words.empty() ? absl::StrCat("the table ", table->source()) : table_words,
                                    table->rows().front().mjd, table->rows().back().mjd));
  }
  if (constants.ut1_minus_utc_s) parts.push_back(absl::StrFormat("UT1 - UTC = %g s", *constants.ut1_minus_utc_s));
  if (constants.xp_arcsec) parts.push_back(absl::StrFormat("xp = %g arcsec", *constants.xp_arcsec));
  if (constants.yp_arcsec) parts.push_back(absl::StrFormat("yp = %g arcsec", *constants.yp_arcsec));
  if (parts.empty()) return "none (UT1 - UTC = 0, no polar motion)";
  return absl::StrJoin(parts, "; ");
}

absl::StatusOr<EopOutsidePolicy> ParseEopOutsidePolicy(absl::string_view name) {
  if (name == "nearest") return EopOutsidePolicy::kNearestWithWarning;
  if (name == "error") return EopOutsidePolicy::kError;
  return absl::InvalidArgumentError(absl::StrFormat("eop outside policy = \"%s\"; must be nearest or error", name));
}

absl::StatusOr<EopTable> EopTable::Parse(absl::string_view text, absl::string_view source) {
  if (absl::StrContains(text, "C04")) return ParseC04(text, source);
  return ParseFinals2000A(text, source);
}

absl::StatusOr<EopTable> EopTable::ParseC04(absl::string_view text, absl::string_view source) {
  // Data lines: year month day MJD x y UT1-UTC LOD dX dY and their errors, whitespace separated.
  std::vector<EopRow> rows;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    std::vector<absl::string_view> f = absl::StrSplit(line, ' ', absl::SkipWhitespace());
    if (f.size() < 7) continue;
    int year = 0;
    if (f[0].size() != 4 || !absl::SimpleAtoi(f[0], &year)) continue;  // header or comment
    int month = 0, day = 0;
    int64_t mjd = 0;
    double x = 0, y = 0, dut1 = 0;
    if (!absl::SimpleAtoi(f[1], &month) || !absl::SimpleAtoi(f[2], &day) || !absl::SimpleAtoi(f[3], &mjd) ||
        !absl::SimpleAtod(f[4], &x) || !absl::SimpleAtod(f[5], &y) || !absl::SimpleAtod(f[6], &dut1) ||
        !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(dut1)) {
      return LineError(source, line_number, "cannot read an IERS C04 row (year month day MJD x y UT1-UTC ...)");
    }
    double djm0 = 0, djm = 0;
    if (eraCal2jd(year, month, day, &djm0, &djm) != 0 || static_cast<int64_t>(djm) != mjd) {
      return LineError(source, line_number,
                       absl::StrFormat("date %04d-%02d-%02d does not match MJD %d", year, month, day, mjd));
    }
    if (mjd < kMjdFirstIntegerUtc) continue;
    rows.push_back({mjd, dut1, x, y, false});
  }
  if (rows.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: no IERS C04 rows from 1972 on found", source));
  }
  return FromRows(std::move(rows), source);
}

absl::StatusOr<EopTable> EopTable::ParseFinals2000A(absl::string_view text, absl::string_view source) {
  // Columns (1-based) from the IERS readme.finals2000A: MJD 8-15, PM flag 17, PM-x 19-27,
  // PM-y 38-46, UT1 flag 58, UT1-UTC 59-68; Bulletin B PM-x 135-144, PM-y 145-154,
  // UT1-UTC 155-165, used when present (final values).
  std::vector<EopRow> rows;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (absl::StripAsciiWhitespace(line).empty()) continue;
    bool malformed = false;
    const std::optional<double> mjd = FixedField(line, 8, 8, &malformed);
    const std::optional<double> xa = FixedField(line, 19, 9, &malformed);
    const std::optional<double> ya = FixedField(line, 38, 9, &malformed);
    const std::optional<double> ua = FixedField(line, 59, 10, &malformed);
    const std::optional<double> xb = FixedField(line, 135, 10, &malformed);
    const std::optional<double> yb = FixedField(line, 145, 10, &malformed);
    const std::optional<double> ub = FixedField(line, 155, 11, &malformed);
    // The field is F8.2, so a whole MJD from 0 to 99999; the range check also keeps the
    // conversion to an integer defined for any number the field can be made to hold.
    if (malformed || !mjd.has_value() || *mjd != std::floor(*mjd) || *mjd < 0 || *mjd > 99999) {
      return LineError(source, line_number,
                       "cannot read a finals2000A row (fixed columns: MJD 8-15, PM-x 19-27, "
                       "PM-y 38-46, UT1-UTC 59-68)");
    }
    if (!ua.has_value() || !xa.has_value() || !ya.has_value()) break;  // end of predictions
    EopRow row;
    row.mjd = static_cast<int64_t>(*mjd);
    if (row.mjd < kMjdFirstIntegerUtc) continue;
    const bool have_b = xb.has_value() && yb.has_value() && ub.has_value();
    row.xp_arcsec = have_b ? *xb : *xa;
    row.yp_arcsec = have_b ? *yb : *ya;
    row.ut1_minus_utc_s = have_b ? *ub : *ua;
    row.predicted = !have_b && ((line.size() >= 17 && line[16] == 'P') || (line.size() >= 58 && line[57] == 'P'));
    rows.push_back(row);
  }
  if (rows.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: no Earth orientation rows found (expected IERS 14 C04 or finals2000A)", source));
  }
  return FromRows(std::move(rows), source);
}

absl::StatusOr<EopTable> EopTable::FromRows(std::vector<EopRow> rows, absl::string_view source) {
  if (rows.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: Earth orientation table is empty", source));
  }
  EopTable table;
  table.source_ = std::string(source);
  table.nodes_.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const EopRow& r = rows[i];
    const std::string field = absl::StrFormat("%s row %d (MJD %d)", source, i, r.mjd);
    if (i > 0 && r.mjd <= rows[i - 1].mjd) {
      return absl::InvalidArgumentError(absl::StrFormat("%s: MJD %d follows MJD %d; rows must be in increasing order",
                                                        field, r.mjd, rows[i - 1].mjd));
    }
    if (!std::isfinite(r.ut1_minus_utc_s) || std::abs(r.ut1_minus_utc_s) > 1.0) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: UT1-UTC = %g s; must be finite and within ±1 s", field, r.ut1_minus_utc_s));
    }
    if (!std::isfinite(r.xp_arcsec) || !std::isfinite(r.yp_arcsec) || std::abs(r.xp_arcsec) > 2.0 ||
        std::abs(r.yp_arcsec) > 2.0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: polar motion (%g, %g) arcsec; must be finite and within ±2 arcsec", field, r.xp_arcsec, r.yp_arcsec));
    }
    ASSIGN_OR_RETURN(const TaiTime t, TaiFromUtc({r.mjd, 0}, nullptr));
    ASSIGN_OR_RETURN(const double dat, TaiMinusUtcSeconds(r.mjd, nullptr));
    table.nodes_.push_back(
        {t.ns, r.ut1_minus_utc_s - dat, r.xp_arcsec * kArcsecToRad, r.yp_arcsec * kArcsecToRad, r.predicted});
  }
  table.rows_ = std::move(rows);
  return table;
}

absl::StatusOr<EarthOrientation> EopTable::At(TaiTime t, EopOutsidePolicy policy, Warnings* warnings) const {
  const auto node_value = [](const Node& n) { return EarthOrientation{n.ut1_minus_tai_s, n.xp_rad, n.yp_rad}; };
  const Node& first = nodes_.front();
  const Node& last = nodes_.back();
  if (t.ns < first.tai_ns || t.ns > last.tai_ns) {
    if (policy == EopOutsidePolicy::kError) {
      return absl::OutOfRangeError(absl::StrFormat("%s is outside the Earth orientation table %s (MJD %d to %d)",
                                                   FormatIsoUtc(t), source_, rows_.front().mjd, rows_.back().mjd));
    }
    if (warnings != nullptr) {
      warnings->Add(absl::StrFormat("outside the Earth orientation table %s (MJD %d to %d): the values of its "
                                    "nearest row are used",
                                    source_, rows_.front().mjd, rows_.back().mjd),
                    t);
    }
    return node_value(t.ns < first.tai_ns ? first : last);
  }
  auto upper =
      std::upper_bound(nodes_.begin(), nodes_.end(), t.ns, [](int64_t v, const Node& n) { return v < n.tai_ns; });
  if (upper == nodes_.end()) return node_value(last);  // exactly at the last node
  const Node& b = *upper;
  const Node& a = *(upper - 1);
  const double f = static_cast<double>(t.ns - a.tai_ns) / static_cast<double>(b.tai_ns - a.tai_ns);
  if ((a.predicted || b.predicted) && warnings != nullptr) {
    warnings->Add(absl::StrFormat("Earth orientation comes from predicted rows of %s", source_), t);
  }
  return EarthOrientation{a.ut1_minus_tai_s + f * (b.ut1_minus_tai_s - a.ut1_minus_tai_s),
                          a.xp_rad + f * (b.xp_rad - a.xp_rad), a.yp_rad + f * (b.yp_rad - a.yp_rad)};
}

std::vector<EopRow> EopTable::RowsCovering(TaiTime begin, TaiTime end) const {
  size_t lo = 0, hi = nodes_.size();
  while (lo + 1 < nodes_.size() && nodes_[lo + 1].tai_ns <= begin.ns) ++lo;
  for (size_t i = lo; i < nodes_.size(); ++i) {
    if (nodes_[i].tai_ns >= end.ns) {
      hi = i + 1;
      break;
    }
  }
  return std::vector<EopRow>(rows_.begin() + lo, rows_.begin() + hi);
}

absl::StatusOr<double> Ut1MinusTai(TaiTime t, double ut1_minus_utc_s, Warnings* warnings) {
  ASSIGN_OR_RETURN(const UtcDayTime utc, UtcFromTai(t, warnings));
  ASSIGN_OR_RETURN(const double dat, TaiMinusUtcSeconds(utc.mjd, warnings));
  return ut1_minus_utc_s - dat;
}

EarthOrientationProvider::EarthOrientationProvider(const EopTable* table, EopConstants constants,
                                                   EopOutsidePolicy policy)
    : table_(table), constants_(constants), policy_(policy) {}

absl::StatusOr<EarthOrientation> EarthOrientationProvider::At(TaiTime t, Warnings* warnings) const {
  return At(t, EopConstants{}, warnings);
}

absl::StatusOr<EarthOrientation> EarthOrientationProvider::At(TaiTime t, const EopConstants& per_sample,
                                                              Warnings* warnings) const {
  const auto pick = [](const std::optional<double>& a, const std::optional<double>& b) {
    return a.has_value() ? a : b;
  };
  const std::optional<double> dut1 = pick(per_sample.ut1_minus_utc_s, constants_.ut1_minus_utc_s);
  const std::optional<double> xp = pick(per_sample.xp_arcsec, constants_.xp_arcsec);
  const std::optional<double> yp = pick(per_sample.yp_arcsec, constants_.yp_arcsec);
  EarthOrientation eo;
  const bool need_table = !dut1.has_value() || !xp.has_value() || !yp.has_value();
  if (need_table && table_ != nullptr) {
    ASSIGN_OR_RETURN(eo, table_->At(t, policy_, warnings));
  } else if (need_table && warnings != nullptr) {
    if (!dut1.has_value()) {
      warnings->Add(
          "no Earth orientation data given: UT1-UTC = 0 assumed (0.9 s of UT1 error is a 13.5 arcsec "
          "yaw error); give --eop or --dut1");
    }
    if (!xp.has_value() || !yp.has_value()) {
      warnings->Add("no polar motion given: xp = yp = 0 assumed (up to about 0.5 arcsec); give --eop or --xp/--yp");
    }
  }
  if (dut1.has_value()) {
    RETURN_IF_ERROR(CheckFinite(*dut1, "dut1_s"));
    ASSIGN_OR_RETURN(eo.ut1_minus_tai_s, Ut1MinusTai(t, *dut1, warnings));
  } else if (table_ == nullptr) {
    ASSIGN_OR_RETURN(eo.ut1_minus_tai_s, Ut1MinusTai(t, 0.0, warnings));
  }
  if (xp.has_value()) {
    RETURN_IF_ERROR(CheckFinite(*xp, "xp_arcsec"));
    eo.xp_rad = *xp * kArcsecToRad;
  }
  if (yp.has_value()) {
    RETURN_IF_ERROR(CheckFinite(*yp, "yp_arcsec"));
    eo.yp_rad = *yp * kArcsecToRad;
  }
  return eo;
}

}  // namespace starref
