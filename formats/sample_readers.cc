#include "formats/sample_readers.h"

#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/samples.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/file_util.h"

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

absl::StatusOr<std::array<double, 4>> ReadNumbers(const CsvReader& csv, const std::array<int, 4>& columns, int n) {
  std::array<double, 4> v{};
  for (int k = 0; k < n; ++k) {
    ASSIGN_OR_RETURN(v[k], csv.Number(columns[k]));
  }
  return v;
}

}  // namespace

absl::StatusOr<std::unique_ptr<TimedCsv>> TimedCsv::Open(const std::string& path, TimeScale scale) {
  auto f = std::unique_ptr<TimedCsv>(new TimedCsv());
  f->in_.open(path);
  RETURN_IF_ERROR(CheckReadableFile(path));
  if (!f->in_) return absl::UnavailableError(absl::StrFormat("%s: cannot open", path));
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
    *status = csv_->ErrorAt(
        static_cast<int>(csv_->field_count()) - 1,
        absl::StrFormat("the row has %d fields; the header has %d", csv_->field_count(), csv_->header().size()));
    return true;
  }
  const absl::string_view text = csv_->Field(time_column_);
  absl::StatusOr<TaiTime> parsed = ParseTimeText(scale_, text, warnings);
  if (!parsed.ok()) return fail(parsed.status());
  if (last_ && *parsed <= *last_) {
    return fail(absl::InvalidArgumentError(
        absl::StrFormat("time %s is not after that of line %d; rows must be in strictly increasing time "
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
  absl::StatusOr<std::array<double, 4>> q = ReadNumbers(csv, q_, 4);
  RETURN_IF_ERROR(q.status());
  bool valid = true;
  if (valid_ && !csv.Field(*valid_).empty()) {
    const absl::string_view v = csv.Field(*valid_);
    if (v != "0" && v != "1") return csv.ErrorAt(*valid_, absl::StrFormat("\"%s\"; must be 1 or 0", Excerpt(v)));
    valid = v == "1";
  }
  absl::StatusOr<IhdstSample> sample = IhdstSampleFromValues(s.t, *q, valid);
  if (!sample.ok()) return csv.Locate(q_[0], sample.status());
  s = *sample;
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
  InsValues v;
  v.t = s.t;
  ASSIGN_OR_RETURN(v.lat_deg, csv.Number(cols_.lat));
  ASSIGN_OR_RETURN(v.lon_deg, csv.Number(cols_.lon));
  ASSIGN_OR_RETURN(v.alt_m, csv.Number(cols_.alt));
  v.euler = cols_.euler.has_value();
  const std::array<int, 4> attitude_columns =
      v.euler ? std::array<int, 4>{(*cols_.euler)[0], (*cols_.euler)[1], (*cols_.euler)[2], -1} : *cols_.q;
  ASSIGN_OR_RETURN(v.attitude, ReadNumbers(csv, attitude_columns, v.euler ? 3 : 4));
  SampleValue bad = SampleValue::kNone;
  absl::StatusOr<InsSample> sample = InsSampleFromValues(v, &bad);
  if (!sample.ok()) {
    const int column = bad == SampleValue::kLatitude    ? cols_.lat
                       : bad == SampleValue::kLongitude ? cols_.lon
                       : bad == SampleValue::kAltitude  ? cols_.alt
                       : bad == SampleValue::kPitch     ? attitude_columns[1]
                       : bad == SampleValue::kYaw       ? attitude_columns[2]
                                                        : attitude_columns[0];
    return csv.Locate(column, sample.status());
  }
  s = *sample;
  return std::optional<InsSample>(s);
}

}  // namespace starref
