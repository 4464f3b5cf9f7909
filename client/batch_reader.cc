#include "client/batch_reader.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/samples.h"
#include "core/status_macros.h"

namespace starref {
absl::StatusOr<std::unique_ptr<BatchReader>> BatchReader::Open(const std::string& ihdst_path,
                                                               const std::string& ins_path, TimeScale scale,
                                                               TimeScale ins_scale, size_t max_samples,
                                                               double max_span_s, QuaternionNormRule rule,
                                                               const InputConventions& conventions) {
  auto r = std::unique_ptr<BatchReader>(new BatchReader());
  r->scale_ = scale;
  r->rule_ = rule;
  r->conventions_ = conventions;
  r->max_samples_ = std::max<size_t>(1, max_samples);
  r->max_span_ns_ = std::llround(max_span_s * 1e9);
  ASSIGN_OR_RETURN(IhdstReader ihdst, IhdstReader::Open(ihdst_path, scale, rule, conventions));
  r->ihdst_.emplace(std::move(ihdst));
  ASSIGN_OR_RETURN(r->ins_, TimedCsv::Open(ins_path, ins_scale));
  ASSIGN_OR_RETURN(r->ins_cols_, FindInsColumns(r->ins_->csv()));
  return r;
}

absl::Status BatchReader::Fill(bool ins, Warnings* warnings) {
  if (!ins) {
    if (next_ihdst_) return absl::OkStatus();
    ASSIGN_OR_RETURN(next_ihdst_sample_, ihdst_->Next(warnings, &next_ihdst_printed_));
    if (next_ihdst_sample_) next_ihdst_ = next_ihdst_sample_->t;
    return absl::OkStatus();
  }
  if (next_ins_) return absl::OkStatus();
  absl::Status status;
  TaiTime t;
  if (ins_->Next(&status, &t, warnings)) {
    RETURN_IF_ERROR(status);
    next_ins_ = t;
  }
  return absl::OkStatus();
}

// Each row is checked as it is read, so that a bad one is named by file, line and column, not by
// batch. Quaternions travel as printed unless only the file's looser tolerance (by decimals)
// admits them.
absl::Status BatchReader::AppendIhdst(v1::IhdstColumns* out) {
  const IhdstSample& s = *next_ihdst_sample_;
  absl::StatusOr<int64_t> ns = FromTai(scale_, s.t, nullptr);
  if (!ns.ok()) return absl::Status(ns.status().code(), absl::StrCat(ihdst_->Where(), ": ", ns.status().message()));
  out->add_time_ns(*ns);
  const std::array<double, 4> q = ComponentsForUnitNormCheck(next_ihdst_printed_, s.q_is);
  out->add_q_is_w(q[0]);
  out->add_q_is_x(q[1]);
  out->add_q_is_y(q[2]);
  out->add_q_is_z(q[3]);
  if (ihdst_->has_valid_column()) {
    while (out->valid_size() < out->time_ns_size() - 1) out->add_valid(true);
    out->add_valid(s.valid);
  } else if (out->valid_size() > 0) {
    out->add_valid(true);
  }
  return absl::OkStatus();
}

absl::Status BatchReader::AppendIns(v1::InsColumns* out) {
  const CsvReader& csv = ins_->csv();
  InsValues printed;
  ASSIGN_OR_RETURN(const InsSample s, InsSampleFromRow(csv, *next_ins_, ins_cols_, rule_, &printed, conventions_));
  ASSIGN_OR_RETURN(const int64_t ns, FromTai(scale_, *next_ins_, nullptr));
  out->add_time_ns(ns);
  // As printed, so that the server computes from the file's values.
  out->add_lat_deg(printed.lat_deg);
  out->add_lon_deg(printed.lon_deg);
  out->add_alt_m(printed.alt_m);
  const std::array<double, 4>& a = printed.attitude;
  if (printed.euler) {
    out->add_roll_deg(a[0]);
    out->add_pitch_deg(a[1]);
    out->add_yaw_deg(a[2]);
  } else {
    const std::array<double, 4> q = ComponentsForUnitNormCheck(a, s.q_ng);
    out->add_q_ng_w(q[0]);
    out->add_q_ng_x(q[1]);
    out->add_q_ng_y(q[2]);
    out->add_q_ng_z(q[3]);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<v1::SampleBatch>> BatchReader::Next(Warnings* warnings) {
  v1::SampleBatch batch;
  size_t count = 0;
  std::optional<TaiTime> first;
  while (count < max_samples_) {
    RETURN_IF_ERROR(Fill(false, warnings));
    RETURN_IF_ERROR(Fill(true, warnings));
    if (!next_ihdst_ && !next_ins_) break;
    const bool take_ins = next_ins_ && (!next_ihdst_ || *next_ins_ <= *next_ihdst_);
    const TaiTime t = take_ins ? *next_ins_ : *next_ihdst_;
    if (first && t.ns - first->ns > max_span_ns_) break;
    if (!first) first = t;
    if (take_ins) {
      RETURN_IF_ERROR(AppendIns(batch.mutable_ins()));
      next_ins_.reset();
    } else {
      RETURN_IF_ERROR(AppendIhdst(batch.mutable_ihdst()));
      next_ihdst_.reset();
    }
    ++count;
  }
  if (count == 0) return std::optional<v1::SampleBatch>();
  batch.set_sequence(++sequence_);
  batch_start_ = *first;
  return std::optional<v1::SampleBatch>(std::move(batch));
}

absl::StatusOr<std::pair<TaiTime, TaiTime>> TimeSpan(const std::string& path, TimeScale scale) {
  if (IsAemFile(path)) {
    ASSIGN_OR_RETURN(const std::unique_ptr<AemReader> aem, AemReader::Open(path));
    std::optional<TaiTime> first, last;
    while (true) {
      ASSIGN_OR_RETURN(const std::optional<AemAttitude> a, aem->Next(nullptr));
      if (!a) break;
      if (!first) first = a->t;
      last = a->t;
    }
    if (!first) return absl::InvalidArgumentError(absl::StrFormat("%s: no useable attitudes", path));
    return std::make_pair(*first, *last);
  }
  ASSIGN_OR_RETURN(std::unique_ptr<TimedCsv> csv, TimedCsv::Open(path, scale));
  absl::Status status;
  TaiTime t, first, last;
  bool any = false;
  while (csv->Next(&status, &t, nullptr)) {
    RETURN_IF_ERROR(status);
    if (!any) first = t;
    last = t;
    any = true;
  }
  if (!any) return absl::InvalidArgumentError(absl::StrFormat("%s: no samples", path));
  return std::make_pair(first, last);
}

}  // namespace starref
