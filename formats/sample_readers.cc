#include "formats/sample_readers.h"

#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
absl::StatusOr<std::array<int, 4>> QuaternionColumns(const CsvReader& csv) {
  std::array<int, 4> q;
  int k = 0;
  for (const char* name : {"qw", "qx", "qy", "qz"}) {
    ASSIGN_OR_RETURN(q[k++], csv.RequiredColumn(name));
  }
  return q;
}

absl::StatusOr<InsColumnSet> FindInsColumns(const CsvReader& csv) {
  InsColumnSet c;
  ASSIGN_OR_RETURN(c.lat, csv.RequiredColumn("lat_deg"));
  ASSIGN_OR_RETURN(c.lon, csv.RequiredColumn("lon_deg"));
  ASSIGN_OR_RETURN(c.alt, csv.RequiredColumn("alt_m"));
  if (csv.Column("roll_deg") || csv.Column("pitch_deg") || csv.Column("yaw_deg")) {
    std::array<int, 3> e;
    int k = 0;
    for (const char* name : {"roll_deg", "pitch_deg", "yaw_deg"}) {
      ASSIGN_OR_RETURN(e[k++], csv.RequiredColumn(name));
    }
    c.euler = e;
  } else if (csv.Column("qw")) {
    ASSIGN_OR_RETURN(c.q, QuaternionColumns(csv));
  } else {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s:1: missing the attitude: either roll_deg, pitch_deg, yaw_deg or qw, qx, qy, qz", csv.name()));
  }
  return c;
}

namespace {

absl::StatusOr<Eigen::Quaterniond> ReadQuaternion(const CsvReader& csv, const std::array<int, 4>& c,
                                                  const char* name) {
  std::array<double, 4> v;
  for (int k = 0; k < 4; ++k) {
    ASSIGN_OR_RETURN(v[k], csv.Number(c[k]));
  }
  absl::StatusOr<Eigen::Quaterniond> q = NormalizedUnitQuaternion(v[0], v[1], v[2], v[3], name);
  if (!q.ok()) return csv.Locate(c[0], q.status());
  return q;
}

}  // namespace

absl::StatusOr<std::unique_ptr<TimedCsv>> TimedCsv::Open(const std::string& path, TimeScale scale) {
  auto f = std::unique_ptr<TimedCsv>(new TimedCsv());
  f->in_.open(path);
  if (!f->in_) return absl::NotFoundError(absl::StrFormat("%s: cannot open", path));
  ASSIGN_OR_RETURN(CsvReader csv, CsvReader::Open(&f->in_, path));
  f->csv_.emplace(std::move(csv));
  f->scale_ = scale;
  ASSIGN_OR_RETURN(f->time_column_, f->csv_->RequiredColumn("time"));
  return f;
}

bool TimedCsv::Next(absl::Status* status, TaiTime* t, Warnings* warnings) {
  if (!csv_->Next()) return false;
  const auto fail = [&](const absl::Status& s) {
    *status = csv_->Locate(time_column_, s);
    return true;
  };
  if (csv_->field_count() != csv_->header().size()) {
    *status = csv_->ErrorAt(static_cast<int>(csv_->field_count()) - 1,
                            absl::StrFormat("the row has %d fields; the header has %d",
                                            csv_->field_count(), csv_->header().size()));
    return true;
  }
  const absl::string_view text = csv_->Field(time_column_);
  absl::StatusOr<TaiTime> parsed = ParseTimeText(scale_, text, warnings);
  if (!parsed.ok()) return fail(parsed.status());
  if (last_ && *parsed <= *last_) {
    return fail(absl::InvalidArgumentError(absl::StrFormat(
        "time %s is not after that of line %d; rows must be in strictly increasing time "
        "(no duplicates)",
        text, last_line_)));
  }
  if (scale_ == TimeScale::kUtc && !LooksLikeIsoDate(text)) {
    if (!first_posix_) first_posix_ = *parsed;
    if (absl::Status s = CheckNoLeapSecondBetween(*first_posix_, *parsed); !s.ok()) return fail(s);
  }
  last_ = *parsed;
  last_line_ = csv_->line_number();
  *t = *parsed;
  *status = absl::OkStatus();
  return true;
}

absl::StatusOr<IhdstReader> IhdstReader::Open(const std::string& path, TimeScale scale) {
  IhdstReader r;
  ASSIGN_OR_RETURN(r.file_, TimedCsv::Open(path, scale));
  ASSIGN_OR_RETURN(r.q_, QuaternionColumns(r.file_->csv()));
  r.valid_ = r.file_->csv().Column("valid");
  return r;
}

absl::StatusOr<std::optional<IhdstSample>> IhdstReader::Next(Warnings* warnings) {
  absl::Status status;
  IhdstSample s;
  if (!file_->Next(&status, &s.t, warnings)) return std::optional<IhdstSample>();
  RETURN_IF_ERROR(status);
  const CsvReader& csv = file_->csv();
  ASSIGN_OR_RETURN(s.q_is, ReadQuaternion(csv, q_, "q_is"));
  if (valid_ && !csv.Field(*valid_).empty()) {
    const absl::string_view v = csv.Field(*valid_);
    if (v != "0" && v != "1") return csv.ErrorAt(*valid_, absl::StrFormat("\"%s\"; must be 1 or 0", v));
    s.valid = v == "1";
  }
  return std::optional<IhdstSample>(s);
}

absl::StatusOr<InsReader> InsReader::Open(const std::string& path, TimeScale scale) {
  InsReader r;
  ASSIGN_OR_RETURN(r.file_, TimedCsv::Open(path, scale));
  ASSIGN_OR_RETURN(r.cols_, FindInsColumns(r.file_->csv()));
  return r;
}

absl::StatusOr<std::optional<InsSample>> InsReader::Next(Warnings* warnings) {
  absl::Status status;
  InsSample s;
  if (!file_->Next(&status, &s.t, warnings)) return std::optional<InsSample>();
  RETURN_IF_ERROR(status);
  const CsvReader& csv = file_->csv();
  ASSIGN_OR_RETURN(const double lat, csv.Number(cols_.lat));
  ASSIGN_OR_RETURN(const double lon, csv.Number(cols_.lon));
  ASSIGN_OR_RETURN(const double alt, csv.Number(cols_.alt));
  const auto located = [&](int column, const absl::Status& st) { return st.ok() ? st : csv.Locate(column, st); };
  RETURN_IF_ERROR(located(cols_.lat, CheckInRange(lat, -90, 90, "lat_deg")));
  RETURN_IF_ERROR(located(cols_.lon, CheckInRange(lon, kMinLongitudeDeg, kMaxLongitudeDeg, "lon_deg")));
  RETURN_IF_ERROR(located(cols_.alt, CheckInRange(alt, kMinAltitudeM, kMaxAltitudeM, "alt_m")));
  ASSIGN_OR_RETURN(s.position, GeodeticFromDegrees(lat, lon, alt, "ins"));
  if (cols_.euler) {
    std::array<double, 3> e;
    for (int k = 0; k < 3; ++k) {
      ASSIGN_OR_RETURN(e[k], csv.Number((*cols_.euler)[k]));
    }
    RETURN_IF_ERROR(located((*cols_.euler)[1], CheckInRange(e[1], -90, 90, "pitch_deg")));
    s.q_ng = QuaternionFromEuler({e[0] * kDegToRad, e[1] * kDegToRad, e[2] * kDegToRad});
  } else {
    ASSIGN_OR_RETURN(s.q_ng, ReadQuaternion(csv, *cols_.q, "q_ng"));
  }
  return std::optional<InsSample>(s);
}

}  // namespace starref
