#include "formats/sample_readers.h"

#include <algorithm>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/frames.h"
#include "core/rotation.h"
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
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d: missing the attitude: either roll_deg, pitch_deg, yaw_deg or qw, qx, qy, qz",
                        csv.name(), csv.header_line_number()));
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
  if (IsAemFile(path)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s is a CCSDS AEM, which holds attitudes only: it can stand for the tracker file; this one needs CSV "
        "columns (an INS file: time, lat_deg, lon_deg, alt_m and the attitude)",
        path));
  }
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
  if (absl::Status count = csv_->CheckFieldCount(); !count.ok()) {
    *status = count;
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

double QuaternionNormRule::ToleranceFor(const CsvReader& csv, const std::array<int, 4>& columns) const {
  int fewest = DecimalPlaces(csv.Field(columns[0]));
  for (int k = 1; k < 4; ++k) fewest = std::min(fewest, DecimalPlaces(csv.Field(columns[k])));
  return ToleranceForDecimals(fewest);
}

double QuaternionNormRule::ToleranceForDecimals(int fewest_decimals) const {
  return fixed_tolerance ? *fixed_tolerance : QuaternionNormTolerance(fewest_decimals);
}

absl::Status QuaternionNormRule::Explain(const absl::Status& refused) const {
  if (refused.ok() || !absl::StrContains(refused.message(), " norm = ")) return refused;
  return absl::Status(refused.code(),
                      absl::StrCat(refused.message(), fixed_tolerance ? " (--quaternion-norm-tolerance)"
                                                                      : " (the tolerance follows the decimals printed; "
                                                                        "--quaternion-norm-tolerance sets another)"));
}

absl::StatusOr<IhdstSample> IhdstSampleFromRow(const CsvReader& csv, TaiTime t, const std::array<int, 4>& q_columns,
                                               const std::optional<int>& valid_column, const QuaternionNormRule& rule,
                                               std::array<double, 4>* q_is_as_printed,
                                               const InputConventions& conventions) {
  absl::StatusOr<std::array<double, 4>> numbers = ReadNumbers(csv, q_columns, 4);
  RETURN_IF_ERROR(numbers.status());
  const std::array<double, 4> q = TrackerQuaternionFromColumns(conventions, *numbers);
  if (q_is_as_printed != nullptr) *q_is_as_printed = q;
  bool valid = true;
  if (valid_column && !csv.Field(*valid_column).empty()) {
    const absl::string_view v = csv.Field(*valid_column);
    if (v != "0" && v != "1") return csv.ErrorAt(*valid_column, absl::StrFormat("\"%s\"; must be 1 or 0", Excerpt(v)));
    valid = v == "1";
  }
  absl::StatusOr<IhdstSample> sample = IhdstSampleFromValues(t, q, valid, rule.ToleranceFor(csv, q_columns));
  if (!sample.ok()) return csv.Locate(q_columns[0], rule.Explain(sample.status()));
  return sample;
}

absl::StatusOr<InsSample> InsSampleFromRow(const CsvReader& csv, TaiTime t, const InsColumnSet& cols,
                                           const QuaternionNormRule& rule, InsValues* as_printed,
                                           const InputConventions& conventions) {
  InsValues v;
  v.t = t;
  ASSIGN_OR_RETURN(v.lat_deg, csv.Number(cols.lat));
  ASSIGN_OR_RETURN(v.lon_deg, csv.Number(cols.lon));
  ASSIGN_OR_RETURN(v.alt_m, csv.Number(cols.alt));
  v.euler = cols.euler.has_value();
  const std::array<int, 4> attitude_columns =
      v.euler ? std::array<int, 4>{(*cols.euler)[0], (*cols.euler)[1], (*cols.euler)[2], -1} : *cols.q;
  ASSIGN_OR_RETURN(v.attitude, ReadNumbers(csv, attitude_columns, v.euler ? 3 : 4));
  if (v.euler) {
    const std::array<double, 3> e = InsEulerFromColumns(conventions, {v.attitude[0], v.attitude[1], v.attitude[2]});
    v.attitude = {e[0], e[1], e[2], 0};
  } else {
    v.attitude = InsQuaternionFromColumns(conventions, v.attitude);
  }
  if (!v.euler) v.quaternion_norm_tolerance = rule.ToleranceFor(csv, *cols.q);
  if (as_printed != nullptr) *as_printed = v;
  SampleValue bad = SampleValue::kNone;
  absl::StatusOr<InsSample> sample = InsSampleFromValues(v, &bad);
  if (!sample.ok()) {
    const int column = bad == SampleValue::kLatitude    ? cols.lat
                       : bad == SampleValue::kLongitude ? cols.lon
                       : bad == SampleValue::kAltitude  ? cols.alt
                       : bad == SampleValue::kPitch     ? attitude_columns[1]
                       : bad == SampleValue::kYaw       ? attitude_columns[2]
                                                        : attitude_columns[0];
    return csv.Locate(column, rule.Explain(sample.status()));
  }
  return sample;
}

namespace {

// q_(GCRS, F) for an inertial AEM frame F, or nullopt for any other frame. ICRF (any realisation)
// and GCRF share the GCRS axes; EME2000 (J2000) is the mean equator and equinox of J2000.
std::optional<Eigen::Quaterniond> InertialFrameInGcrs(const std::string& name) {
  if (name == "GCRF" || absl::StartsWith(name, "ICRF")) return Eigen::Quaterniond::Identity();
  if (name == "EME2000" || name == "J2000") return QGcrsJ2000();
  return std::nullopt;
}

}  // namespace

absl::StatusOr<IhdstReader> IhdstReader::Open(const std::string& path, TimeScale scale, QuaternionNormRule rule,
                                              const InputConventions& conventions) {
  IhdstReader r;
  r.rule_ = rule;
  r.conventions_ = conventions;
  if (IsAemFile(path)) {
    ASSIGN_OR_RETURN(r.aem_, AemReader::Open(path));
    return r;
  }
  ASSIGN_OR_RETURN(r.file_, TimedCsv::Open(path, scale));
  ASSIGN_OR_RETURN(r.q_, QuaternionColumns(r.file_->csv()));
  r.valid_ = r.file_->csv().Column("valid");
  return r;
}

std::string IhdstReader::Where() const {
  if (aem_) return aem_->Where(aem_line_);
  return absl::StrFormat("%s:%d", file_->csv().name(), file_->csv().line_number());
}

absl::StatusOr<std::optional<IhdstSample>> IhdstReader::Next(Warnings* warnings,
                                                             std::array<double, 4>* q_is_as_printed) {
  if (aem_) return NextFromAem(warnings, q_is_as_printed);
  absl::Status status;
  TaiTime t;
  if (!file_->Next(&status, &t, warnings)) return std::optional<IhdstSample>();
  RETURN_IF_ERROR(status);
  ASSIGN_OR_RETURN(IhdstSample s, IhdstSampleFromRow(file_->csv(), t, q_, valid_, rule_, q_is_as_printed, conventions_));
  return std::optional<IhdstSample>(s);
}

absl::StatusOr<std::optional<IhdstSample>> IhdstReader::NextFromAem(Warnings* warnings,
                                                                    std::array<double, 4>* q_is_as_printed) {
  ASSIGN_OR_RETURN(const std::optional<AemAttitude> a, aem_->Next(warnings));
  if (!a) return std::optional<IhdstSample>();
  aem_line_ = a->line;
  const AemSegment& segment = aem_->segment();
  if (aem_frames_of_segment_ != segment.number) {
    const std::optional<Eigen::Quaterniond> a_in_gcrs = InertialFrameInGcrs(segment.ref_frame_a);
    const std::optional<Eigen::Quaterniond> b_in_gcrs = InertialFrameInGcrs(segment.ref_frame_b);
    if (a_in_gcrs.has_value() == b_in_gcrs.has_value()) {
      const bool both = a_in_gcrs.has_value();
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: REF_FRAME_A = %s and REF_FRAME_B = %s: %s; a star tracker's attitude is given relative to an "
          "inertial frame, ICRF, GCRF, EME2000 or J2000, as REF_FRAME_A, with the tracker as REF_FRAME_B",
          aem_->Where(segment.ref_frame_a_line), segment.ref_frame_a, segment.ref_frame_b,
          both ? "both are inertial" : "neither is an inertial frame starref knows"));
    }
    tracker_is_frame_b_ = a_in_gcrs.has_value();
    const Eigen::Quaterniond q = tracker_is_frame_b_ ? *a_in_gcrs : *b_in_gcrs;
    q_i_inertial_ = q.w() == 1.0 ? std::nullopt : std::optional<Eigen::Quaterniond>(q);
    aem_frames_of_segment_ = segment.number;
  }
  const std::array<double, 4>& q = a->q_ab_wxyz;
  absl::StatusOr<Eigen::Quaterniond> q_ab = NormalizedUnitQuaternion(
      q[0], q[1], q[2], q[3], "quaternion (QC, Q1, Q2, Q3)", rule_.ToleranceForDecimals(a->fewest_decimals));
  if (!q_ab.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", Where(), rule_.Explain(q_ab.status()).message()));
  }
  // As the file prints it when no rotation is needed (the server then normalises the same numbers
  // this does), else the rotated unit quaternion.
  Eigen::Quaterniond q_is;
  if (!q_i_inertial_) {
    q_is = tracker_is_frame_b_ ? *q_ab : q_ab->conjugate();
    if (q_is_as_printed != nullptr) {
      *q_is_as_printed = tracker_is_frame_b_ ? q : std::array<double, 4>{q[0], -q[1], -q[2], -q[3]};
    }
  } else {
    q_is = (*q_i_inertial_ * (tracker_is_frame_b_ ? *q_ab : q_ab->conjugate())).normalized();
    if (q_is_as_printed != nullptr) *q_is_as_printed = {q_is.w(), q_is.x(), q_is.y(), q_is.z()};
  }
  return std::optional<IhdstSample>(IhdstSample{.t = a->t, .q_is = q_is, .valid = true});
}

absl::StatusOr<InsReader> InsReader::Open(const std::string& path, TimeScale scale, QuaternionNormRule rule,
                                          const InputConventions& conventions) {
  InsReader r;
  r.conventions_ = conventions;
  ASSIGN_OR_RETURN(r.file_, TimedCsv::Open(path, scale));
  ASSIGN_OR_RETURN(r.cols_, FindInsColumns(r.file_->csv()));
  r.rule_ = rule;
  return r;
}

absl::StatusOr<std::optional<InsSample>> InsReader::Next(Warnings* warnings) {
  absl::Status status;
  TaiTime t;
  if (!file_->Next(&status, &t, warnings)) return std::optional<InsSample>();
  RETURN_IF_ERROR(status);
  ASSIGN_OR_RETURN(InsSample s, InsSampleFromRow(file_->csv(), t, cols_, rule_, nullptr, conventions_));
  return std::optional<InsSample>(s);
}

}  // namespace starref
