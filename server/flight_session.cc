#include "server/flight_session.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

absl::Status CheckOrder(const std::vector<TaiTime>& times, std::optional<TaiTime> last, absl::string_view field) {
  for (size_t i = 0; i < times.size(); ++i) {
    if (last && times[i] <= *last) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s[%d].time_ns: %s is not after the previous sample of the stream (%s); times must be strictly "
          "increasing",
          field, i, FormatIsoUtc(times[i]), FormatIsoUtc(*last)));
    }
    last = times[i];
  }
  return absl::OkStatus();
}

// Feeds stored samples into a pass, merged in time order on the IHDST clock (as the offline
// command reads its two files).
absl::Status FeedStored(const std::vector<IhdstSample>& ihdst, const std::vector<InsSample>& ins,
                        FlightAssessment& pass) {
  const int64_t offset_ns = std::llround(pass.pairing_offset_s() * 1e9);
  size_t i = 0, k = 0;
  while (i < ihdst.size() || k < ins.size()) {
    if (k < ins.size() && (i == ihdst.size() || ins[k].t.ns + offset_ns <= ihdst[i].t.ns)) {
      RETURN_IF_ERROR(pass.AddIns(ins[k++]));
    } else {
      RETURN_IF_ERROR(pass.AddIhdst(ihdst[i++]));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<FlightSession>> FlightSession::Create(std::string id, const v1::SessionConfig& config,
                                                                     const EopTable* server_table, size_t max_samples) {
  auto s = std::unique_ptr<FlightSession>(new FlightSession());
  s->max_samples_ = max_samples;
  s->id_ = std::move(id);
  s->config_ = config;
  ASSIGN_OR_RETURN(s->options_, AssessmentOptionsFromProto(config));
  s->options_.refine_running = true;
  ASSIGN_OR_RETURN(s->time_scale_, TimeScaleFromProto(config.time_scale(), "config.time_scale"));
  ASSIGN_OR_RETURN(s->eop_, EarthOrientationFromProto(config.earth_orientation(), server_table,
                                                      "config.earth_orientation"));
  s->provider_.emplace(s->eop_.Provider());
  s->estimate_every_ = std::max<uint32_t>(1, config.estimate_every_batches());
  s->StartLivePass();
  return s;
}

void FlightSession::StartLivePass() {
  live_ = std::make_unique<FlightAssessment>(options_, *provider_, options_.time_offset_s, &warnings_);
}

v1::Session FlightSession::Describe() const {
  std::lock_guard<std::mutex> lock(mu_);
  v1::Session s;
  s.set_session_id(id_);
  *s.mutable_config() = config_;
  s.set_state(finalized_ ? v1::SESSION_STATE_FINALIZED : v1::SESSION_STATE_ACTIVE);
  if (summary_) {
    *s.mutable_epochs() = summary_->epochs();
  } else {
    s.mutable_epochs()->set_paired(static_cast<uint32_t>(live_->estimator().epochs().size()));
    s.mutable_epochs()->set_unpaired(static_cast<uint32_t>(live_->unpaired()));
  }
  s.set_ihdst_samples(static_cast<uint32_t>(ihdst_.size()));
  s.set_ins_samples(static_cast<uint32_t>(ins_.size()));
  return s;
}

uint64_t FlightSession::highest_sequence() const {
  std::lock_guard<std::mutex> lock(mu_);
  return highest_sequence_;
}

absl::StatusOr<BatchOutcome> FlightSession::AddBatch(const v1::SampleBatch& batch, bool want_references) {
  std::vector<std::pair<int, Watcher>> watchers;
  BatchOutcome outcome;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finalized_) {
      return absl::FailedPreconditionError(
          absl::StrFormat("session %s is finalised; it takes no more samples", id_));
    }
    if (batch.sequence() == 0) {
      return absl::InvalidArgumentError("batch.sequence = 0; sequences start at 1 and increase");
    }
    outcome.highest_sequence = highest_sequence_;
    if (batch.sequence() <= highest_sequence_) {
      outcome.duplicate = true;
      return outcome;
    }
    Warnings warnings;
    ASSIGN_OR_RETURN(std::vector<IhdstSample> ihdst, IhdstFromProto(batch.ihdst(), time_scale_, "batch.ihdst", &warnings));
    ASSIGN_OR_RETURN(std::vector<InsSample> ins, InsFromProto(batch.ins(), time_scale_, "batch.ins", &warnings));
    if (ihdst.empty() && ins.empty()) {
      return absl::InvalidArgumentError(absl::StrFormat("batch %d has no samples", batch.sequence()));
    }
    if (ihdst_.size() + ins_.size() + ihdst.size() + ins.size() > max_samples_) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "session %s holds %d samples; batch %d would take it past its limit of %d (--max-session-samples)",
          id_, ihdst_.size() + ins_.size(), batch.sequence(), max_samples_));
    }
    std::vector<TaiTime> ti, tn;
    for (const IhdstSample& s : ihdst) ti.push_back(s.t);
    for (const InsSample& s : ins) tn.push_back(s.t);
    RETURN_IF_ERROR(CheckOrder(ti, ihdst_.empty() ? std::nullopt : std::optional(ihdst_.back().t), "batch.ihdst"));
    RETURN_IF_ERROR(CheckOrder(tn, ins_.empty() ? std::nullopt : std::optional(ins_.back().t), "batch.ins"));
    if (time_scale_ == TimeScale::kUtc) {
      const std::optional<TaiTime> first = !ihdst_.empty() ? std::optional(ihdst_.front().t)
                                           : !ins_.empty() ? std::optional(ins_.front().t)
                                                           : std::nullopt;
      for (const std::vector<TaiTime>* times : {&ti, &tn}) {
        for (TaiTime t : *times) {
          const TaiTime reference = first ? *first : (ti.empty() ? tn.front() : ti.front());
          RETURN_IF_ERROR(CheckNoLeapSecondBetween(reference, t));
        }
      }
    }
    for (size_t i = 0; i < ihdst.size(); ++i) {
      absl::StatusOr<EarthOrientation> eo = provider_->At(ihdst[i].t, &warnings);
      if (!eo.ok()) {
        return absl::Status(eo.status().code(), absl::StrFormat("batch.ihdst[%d]: %s", i, eo.status().message()));
      }
    }
    // Everything checked: apply.
    for (const std::string& w : warnings.list()) warnings_.Add(w);
    const size_t epochs_before = live_->estimator().epochs().size();
    for (const InsSample& s : ins) {
      absl::Status st = live_->AddIns(s);
      if (!st.ok()) return absl::InternalError(absl::StrCat("applying a checked batch: ", st.message()));
    }
    for (const IhdstSample& s : ihdst) {
      absl::Status st = live_->AddIhdst(s);
      if (!st.ok()) return absl::InternalError(absl::StrCat("applying a checked batch: ", st.message()));
    }
    ihdst_.insert(ihdst_.end(), ihdst.begin(), ihdst.end());
    ins_.insert(ins_.end(), ins.begin(), ins.end());
    highest_sequence_ = batch.sequence();
    outcome.highest_sequence = highest_sequence_;
    ++batches_;

    const DecouplingEstimator& estimator = live_->estimator();
    if (estimator.epochs().empty()) return outcome;
    absl::StatusOr<Estimate> est = estimator.RunningEstimate();
    if (!est.ok()) return outcome;
    // The new epochs' errors at this estimate, into the running statistics.
    for (; errors_seen_ < estimator.epochs().size(); ++errors_seen_) {
      const EstimationEpoch& ep = estimator.epochs()[errors_seen_];
      running_after_.Add(AfterCompensationError(ep.q_a, ep.q_b, est->q_x, est->q_y));
    }
    if (want_references) {
      v1::ReferenceColumns refs;
      for (size_t i = epochs_before; i < estimator.epochs().size(); ++i) {
        const EstimationEpoch& ep = estimator.epochs()[i];
        absl::StatusOr<int64_t> ns = FromTai(time_scale_, TaiTime{ep.t_ns}, nullptr);
        refs.add_time_ns(ns.ok() ? *ns : ep.t_ns);
        const Eigen::Quaterniond q_ns = Canonical(ep.q_a);
        refs.add_q_ns_w(q_ns.w());
        refs.add_q_ns_x(q_ns.x());
        refs.add_q_ns_y(q_ns.y());
        refs.add_q_ns_z(q_ns.z());
        const EulerZyx e = EulerFromQuaternion(q_ns);
        refs.add_roll_deg(e.roll * kRadToDeg);
        refs.add_pitch_deg(e.pitch * kRadToDeg);
        refs.add_yaw_deg(e.yaw * kRadToDeg);
        const Eigen::Quaterniond reference = Canonical(ep.q_a * est->q_x);
        refs.add_q_ng_reference_w(reference.w());
        refs.add_q_ng_reference_x(reference.x());
        refs.add_q_ng_reference_y(reference.y());
        refs.add_q_ng_reference_z(reference.z());
      }
      outcome.references = std::move(refs);
    }
    if (batches_ % estimate_every_ != 0) return outcome;
    v1::RunningEstimate running;
    running.set_session_id(id_);
    EstimateToProto(*est, &running);
    running.mutable_epochs()->set_paired(static_cast<uint32_t>(estimator.epochs().size()));
    running.mutable_epochs()->set_unpaired(static_cast<uint32_t>(live_->unpaired()));
    *running.mutable_ame_after_deg() = StatisticsToProto(running_after_.Summarize());
    running.set_highest_sequence(highest_sequence_);
    latest_ = running;
    outcome.estimate = running;
    watchers = watchers_;
  }
  for (const auto& [handle, watcher] : watchers) watcher(*outcome.estimate);
  return outcome;
}

absl::StatusOr<v1::RunningEstimate> FlightSession::Latest() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!latest_) return absl::FailedPreconditionError(absl::StrFormat("session %s has no estimate yet", id_));
  return *latest_;
}

int FlightSession::AddWatcher(Watcher watcher) {
  std::lock_guard<std::mutex> lock(mu_);
  watchers_.emplace_back(next_watcher_, std::move(watcher));
  return next_watcher_++;
}

void FlightSession::RemoveWatcher(int handle) {
  std::lock_guard<std::mutex> lock(mu_);
  std::erase_if(watchers_, [&](const auto& w) { return w.first == handle; });
}

absl::StatusOr<v1::AssessmentSummary> FlightSession::Finalize() {
  std::lock_guard<std::mutex> lock(mu_);
  if (summary_) return *summary_;
  AssessmentOptions one_shot = options_;
  one_shot.refine_running = false;
  std::vector<EpochError> errors;
  ASSIGN_OR_RETURN(
      AssessmentResult result,
      AssessFlight(
          one_shot, *provider_, [&](FlightAssessment& pass) { return FeedStored(ihdst_, ins_, pass); },
          [&](const EpochError& e) { errors.push_back(e); }));
  Warnings merged = warnings_;
  for (const std::string& w : result.warnings) merged.Add(w);
  result.warnings = merged.list();
  v1::AssessmentSummary summary = SummaryToProto(result);
  summary.set_session_id(id_);
  summary.set_flight_id(config_.flight_id());
  summary_ = summary;
  errors_ = std::move(errors);
  finalized_ = true;
  live_.reset();  // the live pass is no longer needed
  StartLivePass();
  return summary;
}

absl::StatusOr<v1::AssessmentSummary> FlightSession::Summary() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!summary_) return absl::FailedPreconditionError(absl::StrFormat("session %s is not finalised", id_));
  return *summary_;
}

absl::StatusOr<std::vector<EpochError>> FlightSession::AttitudeErrors() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!summary_) return absl::FailedPreconditionError(absl::StrFormat("session %s is not finalised", id_));
  return errors_;
}

}  // namespace starref
