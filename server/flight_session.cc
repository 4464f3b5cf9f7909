#include "server/flight_session.h"

#include "server/metrics.h"

#include <cmath>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "core/version.h"
#include "proto/api_limits.h"

namespace starref {
namespace {

// What a replay must rebuild exactly: the estimate without what is there for display (the recent
// errors, the span, the advice), which a snapshot of an earlier version may lack.
v1::RunningEstimate ComparableEstimate(v1::RunningEstimate e) {
  e.clear_recent_errors();
  e.clear_first_epoch_utc();
  e.clear_last_epoch_utc();
  e.clear_first_epoch_time_ns();
  e.clear_last_epoch_time_ns();
  e.clear_weakest_direction();
  e.clear_weakest_direction_sigma_deg();
  e.clear_observability_advice();
  return e;
}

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

constexpr auto kSnapshotEvery = std::chrono::seconds(1);

}  // namespace

uint64_t FlightSession::Tail::Highest(const std::string& stream) const {
  auto it = highest.find(stream);
  return it == highest.end() ? 0 : it->second;
}

absl::StatusOr<std::unique_ptr<FlightSession>> FlightSession::Create(std::string id, const v1::SessionConfig& config,
                                                                     const EopTable* server_table, CommitQueue* queue,
                                                                     size_t max_samples) {
  auto s = std::unique_ptr<FlightSession>(new FlightSession());
  s->queue_ = queue;
  s->max_samples_ = max_samples;
  s->id_ = std::move(id);
  s->config_ = config;
  ASSIGN_OR_RETURN(s->options_, AssessmentOptionsFromProto(config));
  s->options_.estimator.refine_running = true;
  ASSIGN_OR_RETURN(s->time_scale_, TimeScaleFromProto(config.time_scale(), "config.time_scale"));
  ASSIGN_OR_RETURN(s->eop_,
                   EarthOrientationFromProto(config.earth_orientation(), server_table, "config.earth_orientation"));
  s->provider_.emplace(s->eop_.Provider());
  s->estimate_every_ = std::max<uint32_t>(1, config.estimate_every_batches());
  s->StartLivePass();
  return s;
}

absl::StatusOr<std::unique_ptr<FlightSession>> FlightSession::Restore(const StoredSession& stored,
                                                                      const EopTable* server_table, CommitQueue* queue,
                                                                      size_t max_samples, bool follow) {
  v1::SessionConfig config;
  if (!config.ParseFromString(stored.config)) {
    return absl::DataLossError(
        absl::StrFormat("session %s: its stored configuration does not parse", stored.session_id));
  }
  absl::StatusOr<std::unique_ptr<FlightSession>> created =
      Create(stored.session_id, config, server_table, queue, max_samples);
  if (!created.ok()) {
    return absl::Status(created.status().code(),
                        absl::StrFormat("session %s: %s", stored.session_id, created.status().message()));
  }
  std::unique_ptr<FlightSession> s = std::move(*created);
  store::SessionSnapshot snapshot;
  if (stored.snapshot && !snapshot.ParseFromString(*stored.snapshot)) {
    return absl::DataLossError(absl::StrFormat("session %s: its stored snapshot does not parse", stored.session_id));
  }
  if (stored.summary) {
    v1::AssessmentSummary summary;
    if (!summary.ParseFromString(*stored.summary)) {
      return absl::DataLossError(absl::StrFormat("session %s: its stored summary does not parse", stored.session_id));
    }
    s->summary_ = std::move(summary);
    s->lifecycle_.Finalized();
    s->final_description_ = snapshot.session();
    for (const auto& [stream, seq] : snapshot.highest_sequence()) s->stored_.highest[stream] = seq;
    s->accepted_ = s->stored_;
    return s;
  }
  if (follow) {
    s->lease_.Follow();
    s->observed_ = std::move(snapshot);
    if (s->observed_.has_estimate()) s->latest_ = s->observed_.estimate();
    return s;
  }
  std::lock_guard<std::mutex> lock(s->mu_);
  RETURN_IF_ERROR(queue->store()->ReadBatches(stored.session_id, [&](const StoredBatch& b) -> absl::Status {
    v1::SampleBatch batch;
    if (!batch.ParseFromString(b.payload)) {
      return absl::DataLossError(absl::StrFormat("session %s: stored batch %d of stream \"%s\" does not parse",
                                                 stored.session_id, b.sequence, b.stream_id));
    }
    absl::StatusOr<Decoded> decoded = s->CheckLocked(batch, s->accepted_);
    if (!decoded.ok()) {
      return absl::DataLossError(absl::StrFormat("session %s: stored batch %d of stream \"%s\": %s", stored.session_id,
                                                 b.sequence, b.stream_id, decoded.status().message()));
    }
    s->accepted_.highest[b.stream_id] = b.sequence;
    s->stored_ = s->accepted_;
    s->ApplyLocked(b.stream_id, b.sequence, *decoded, false, nullptr);
    return absl::OkStatus();
  }));
  if (stored.snapshot && snapshot.has_estimate() && s->latest_ &&
      snapshot.estimate().highest_sequence() == s->latest_->highest_sequence() &&
      ComparableEstimate(snapshot.estimate()).SerializeAsString() !=
          ComparableEstimate(*s->latest_).SerializeAsString()) {
    s->warnings_.Add("the running estimate rebuilt from the stored batches differs from the stored snapshot");
  }
  return s;
}

void FlightSession::StartLivePass() {
  live_ = std::make_unique<FlightAssessment>(options_, *provider_, options_.alignment.time_offset_s, &warnings_);
}

v1::Session FlightSession::Describe() const {
  std::lock_guard<std::mutex> lock(mu_);
  v1::Session s = DescribeLocked();
  s.set_server_version(kVersion);
  s.set_earth_orientation_source(eop_.SourceText());
  return s;
}

v1::Session FlightSession::DescribeLocked() const {
  if (lease_.role() == SessionLease::Role::kFollower) {
    v1::Session s = observed_.session();
    s.set_session_id(id_);
    *s.mutable_config() = config_;
    if (s.state() == v1::SESSION_STATE_UNSPECIFIED) s.set_state(v1::SESSION_STATE_ACTIVE);
    return s;
  }
  if (final_description_) {
    v1::Session s = *final_description_;
    s.set_state(v1::SESSION_STATE_FINALIZED);
    if (summary_) *s.mutable_epochs() = summary_->epochs();
    DescribeProgressLocked(&s);
    return s;
  }
  v1::Session s;
  s.set_session_id(id_);
  *s.mutable_config() = config_;
  s.set_state(lifecycle_.finalized() ? v1::SESSION_STATE_FINALIZED : v1::SESSION_STATE_ACTIVE);
  if (summary_) {
    *s.mutable_epochs() = summary_->epochs();
  } else {
    s.mutable_epochs()->set_paired(static_cast<uint32_t>(live_->estimator().epochs().size()));
    s.mutable_epochs()->set_unpaired(static_cast<uint32_t>(live_->unpaired()));
  }
  s.set_ihdst_samples(static_cast<uint32_t>(stored_.ihdst));
  s.set_ins_samples(static_cast<uint32_t>(stored_.ins));
  DescribeProgressLocked(&s);
  return s;
}

int64_t FlightSession::SessionTimeNs(int64_t tai_ns) const {
  absl::StatusOr<int64_t> ns = FromTai(time_scale_, TaiTime{tai_ns}, nullptr);
  return ns.ok() ? *ns : tai_ns;  // a UTC instant inside a leap second has none: TAI, as the errors do
}

void FlightSession::AddRecentErrorsLocked(v1::RunningEstimate* running) {
  const EpochLog& epochs = live_->estimator().epochs();
  running->set_first_epoch_utc(FormatIsoUtc(TaiTime{epochs[0].t_ns}));
  running->set_last_epoch_utc(FormatIsoUtc(TaiTime{epochs[epochs.size() - 1].t_ns}));
  running->set_first_epoch_time_ns(SessionTimeNs(epochs[0].t_ns));
  running->set_last_epoch_time_ns(SessionTimeNs(epochs[epochs.size() - 1].t_ns));
  v1::AttitudeErrorColumns& recent = *running->mutable_recent_errors();
  for (const RecentError& e : KeepEvenlySpaced(std::move(recent_after_), kRecentErrorsPerEstimate)) {
    recent.add_time_ns(SessionTimeNs(e.tai_ns));
    recent.add_after_roll_deg(e.after_rad.roll * kRadToDeg);
    recent.add_after_pitch_deg(e.after_rad.pitch * kRadToDeg);
    recent.add_after_yaw_deg(e.after_rad.yaw * kRadToDeg);
  }
  recent_after_.clear();
}

void FlightSession::DescribeProgressLocked(v1::Session* s) const {
  if (summary_) {
    s->set_first_epoch_utc(summary_->first_epoch_utc());
    s->set_last_epoch_utc(summary_->last_epoch_utc());
    s->set_verdict(summary_->verdict());
    s->set_observability(summary_->observability());
    return;
  }
  if (live_ && !live_->estimator().epochs().empty()) {
    s->set_first_epoch_utc(FormatIsoUtc(TaiTime{live_->estimator().epochs()[0].t_ns}));
    s->set_last_epoch_utc(
        FormatIsoUtc(TaiTime{live_->estimator().epochs()[live_->estimator().epochs().size() - 1].t_ns}));
  }
  if (latest_) {
    s->set_verdict(latest_->verdict());
    s->set_observability(latest_->observability());
  }
}

absl::Status FlightSession::StaleStreamLocked(const std::string& stream_id) const {
  return absl::UnavailableError(absl::StrFormat(
      "session %s: a commit failed after this stream opened (%s); reconnect and resume after sequence %d", id_,
      last_commit_failure_.message(), stored_.Highest(stream_id)));
}

StreamAttachment FlightSession::Attach(const std::string& stream_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  return {.highest_sequence = stored_.Highest(stream_id), .generation = generation_};
}

absl::StatusOr<FlightSession::Decoded> FlightSession::CheckLocked(const v1::SampleBatch& batch, Tail& tail) const {
  Decoded d;
  ASSIGN_OR_RETURN(d.ihdst, IhdstFromProto(batch.ihdst(), time_scale_, "batch.ihdst", &d.warnings));
  ASSIGN_OR_RETURN(d.ins, InsFromProto(batch.ins(), time_scale_, "batch.ins", &d.warnings));
  if (d.ihdst.empty() && d.ins.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("batch %d has no samples", batch.sequence()));
  }
  if (tail.ihdst + tail.ins + d.ihdst.size() + d.ins.size() > max_samples_) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "session %s holds %d samples; batch %d would take it past its limit of %d (--max-session-samples)", id_,
        tail.ihdst + tail.ins, batch.sequence(), max_samples_));
  }
  std::vector<TaiTime> ti, tn;
  ti.reserve(d.ihdst.size());
  tn.reserve(d.ins.size());
  for (const IhdstSample& s : d.ihdst) ti.push_back(s.t);
  for (const InsSample& s : d.ins) tn.push_back(s.t);
  RETURN_IF_ERROR(CheckOrder(ti, tail.last_ihdst, "batch.ihdst"));
  RETURN_IF_ERROR(CheckOrder(tn, tail.last_ins, "batch.ins"));
  const TaiTime first = tail.first ? *tail.first : (ti.empty() ? tn.front() : ti.front());
  if (time_scale_ == TimeScale::kUtc) {
    for (const std::vector<TaiTime>* times : {&ti, &tn}) {
      for (TaiTime t : *times) RETURN_IF_ERROR(CheckNoLeapSecondBetween(first, t));
    }
  }
  // Earth orientation is there for a stretch of time (the table's, or always for constants), and
  // the times increase: the first and last samples stand for the batch. If either fails, every
  // sample is tried, so that the error names the first one without it.
  if (!d.ihdst.empty() &&
      (!provider_->At(d.ihdst.front().t, &d.warnings).ok() || !provider_->At(d.ihdst.back().t, &d.warnings).ok())) {
    for (size_t i = 0; i < d.ihdst.size(); ++i) {
      absl::StatusOr<EarthOrientation> eo = provider_->At(d.ihdst[i].t, nullptr);
      if (!eo.ok()) {
        return absl::Status(eo.status().code(), absl::StrFormat("batch.ihdst[%d]: %s", i, eo.status().message()));
      }
    }
  }
  tail.first = first;
  if (!ti.empty()) tail.last_ihdst = ti.back();
  if (!tn.empty()) tail.last_ins = tn.back();
  tail.ihdst += d.ihdst.size();
  tail.ins += d.ins.size();
  return d;
}

absl::Status FlightSession::Submit(const std::string& stream_id, uint64_t generation, const v1::SampleBatch& batch,
                                   bool want_references, BatchDone done) {
  if (batch.sequence() == 0) {
    return absl::InvalidArgumentError("batch.sequence = 0; sequences start at 1 and increase");
  }
  {
    std::lock_guard<std::mutex> session_lock(mu_);
    RETURN_IF_ERROR(RefusalLocked(stream_id, generation));
    const uint64_t seq = batch.sequence();
    const uint64_t highest = accepted_.Highest(stream_id);
    if (seq > highest + 1) {
      // A gap: acknowledging past it would promise batches the session never received.
      return absl::FailedPreconditionError(absl::StrFormat(
          "stream \"%s\" of session %s: batch.sequence = %d, expected %d (the next after %d, the highest "
          "held) or one already held; send batch %d first",
          absl::CHexEscape(stream_id), id_, seq, highest + 1, highest, highest + 1));
    }
    CommitRequest request;
    if (seq <= highest) {
      request = HeldBatchLocked(stream_id, seq, std::move(done));
    } else {
      ASSIGN_OR_RETURN(request, NewBatchLocked(stream_id, generation, batch, want_references, std::move(done)));
    }
    ++in_flight_;
    queue_->SubmitDeferred(std::move(request));
  }
  queue_->RunPending();  // without mu_: the request's callbacks take it
  return absl::OkStatus();
}

absl::Status FlightSession::RefusalLocked(const std::string& stream_id, uint64_t generation) const {
  if (lifecycle_.deleted()) return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id_));
  if (!lifecycle_.takes_batches()) {
    return absl::FailedPreconditionError(absl::StrFormat("session %s is finalised; it takes no more samples", id_));
  }
  if (generation != generation_) return StaleStreamLocked(stream_id);
  if (!lease_.writes()) {
    return absl::UnavailableError(
        absl::StrFormat("session %s is written by another server now; reconnect and resume after sequence %d", id_,
                        stored_.Highest(stream_id)));
  }
  return absl::OkStatus();
}

void FlightSession::BatchFinished() {
  --in_flight_;
  idle_.notify_all();
}

CommitRequest FlightSession::HeldBatchLocked(const std::string& stream_id, uint64_t seq, BatchDone done) {
  // Held, or on its way: acknowledged once whatever is before it in the queue is durable.
  CommitRequest request;
  request.done = [this, stream_id, seq, done = std::move(done)](const absl::Status& s) {
    BatchOutcome outcome{.duplicate = true};
    absl::Status status = s;
    {
      std::lock_guard<std::mutex> lock(mu_);
      BatchFinished();
      outcome.highest_sequence = stored_.Highest(stream_id);
      // Its first copy (another connection's) failed to commit: this one was never checked.
      if (status.ok() && outcome.highest_sequence < seq) status = StaleStreamLocked(stream_id);
    }
    if (status.ok()) {
      done(std::move(outcome));
    } else {
      done(status);
    }
  };
  return request;
}

absl::StatusOr<CommitRequest> FlightSession::NewBatchLocked(const std::string& stream_id, uint64_t generation,
                                                            const v1::SampleBatch& batch, bool want_references,
                                                            BatchDone done) {
  const uint64_t seq = batch.sequence();
  Tail after = accepted_;
  auto decoded = std::make_shared<Decoded>();
  ASSIGN_OR_RETURN(*decoded, CheckLocked(batch, after));
  after.highest[stream_id] = seq;
  accepted_ = after;
  CommitRequest request;
  request.write = {.kind = StoreWrite::Kind::kAppendBatch,
                   .session_id = id_,
                   .stream_id = stream_id,
                   .sequence = seq,
                   .bytes = batch.SerializeAsString(),
                   .lease_epoch = lease_.epoch()};
  // A batch checked against one whose commit failed is dropped.
  request.precheck = [this, generation, stream_id]() -> absl::Status {
    std::lock_guard<std::mutex> lock(mu_);
    if (lifecycle_.deleted()) return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id_));
    if (generation != generation_) return StaleStreamLocked(stream_id);
    return absl::OkStatus();
  };
  // Commits of one session happen in the order of these checks (the request is queued under
  // mu_), so each `after` includes every earlier one.
  request.committed = [this, generation, after = std::move(after)](const absl::Status& s) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!s.ok() && s.GetPayload(kLeaseLostPayload).has_value()) {
      lease_.Lose();
      if (Metrics* m = Metrics::Installed()) m->WriteFenced();
    }
    if (s.ok()) {
      stored_ = after;
    } else if (generation == generation_) {
      // Forget what was accepted beyond what is stored; open streams must resume. (Batches
      // dropped because an earlier one failed belong to the old generation: no new bump.)
      accepted_ = stored_;
      ++generation_;
      last_commit_failure_ = s;
    }
  };
  request.done = [this, stream_id, seq, want_references, decoded, done = std::move(done)](const absl::Status& s) {
    if (!s.ok()) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        BatchFinished();
      }
      done(s);
      return;
    }
    std::vector<Watcher> notify;
    BatchOutcome outcome;
    {
      std::lock_guard<std::mutex> lock(mu_);
      outcome = ApplyLocked(stream_id, seq, *decoded, want_references, &notify);
      BatchFinished();
    }
    if (outcome.estimate) {
      for (const Watcher& w : notify) w(*outcome.estimate);
    }
    done(std::move(outcome));
  };
  return request;
}

BatchOutcome FlightSession::ApplyLocked(const std::string& stream_id, uint64_t sequence, Decoded& decoded,
                                        bool want_references, std::vector<Watcher>* notify) {
  BatchOutcome outcome;
  warnings_.Merge(decoded.warnings);
  const size_t epochs_before = live_->estimator().epochs().size();
  const size_t refinements_before = live_->estimator().refinements();
  // Checked before it was stored; the live pass cannot refuse it.
  (void)live_->AddIns(decoded.ins);
  (void)live_->AddIhdst(decoded.ihdst);
  if (Metrics* m = Metrics::Installed(); m != nullptr && notify != nullptr) {
    m->SamplesIngested(decoded.ihdst.size(), decoded.ins.size());
    if (live_->estimator().refinements() != refinements_before) m->EstimateRefined();
  }
  applied_[stream_id] = sequence;
  outcome.highest_sequence = sequence;
  ++batches_;

  const DecouplingEstimator& estimator = live_->estimator();
  if (estimator.epochs().empty()) return outcome;
  // Most batches send no estimate: their epochs need only its rotations (its uncertainty and
  // observability cost more than the rest of the batch's update).
  absl::StatusOr<std::pair<Eigen::Quaterniond, Eigen::Quaterniond>> attitudes = estimator.RunningAttitudes();
  if (!attitudes.ok()) return outcome;
  const auto& [q_sg, q_nnp] = *attitudes;
  // The new epochs' errors at this estimate, into the running statistics.
  for (; errors_seen_ < estimator.epochs().size(); ++errors_seen_) {
    const EstimationEpoch& ep = estimator.epochs()[errors_seen_];
    const EulerZyx after = AfterCompensationError(ep.q_ns, ep.q_npg, q_sg, q_nnp);
    running_after_.Add(after);
    if (recent_after_.size() >= kMaxRecentErrorsHeld)
      recent_after_ = KeepEvenlySpaced(std::move(recent_after_), kMaxRecentErrorsHeld / 2);
    recent_after_.push_back({ep.t_ns, after});
  }
  if (want_references) {
    for (size_t i = epochs_before; i < estimator.epochs().size(); ++i) {
      if ((i - epochs_before) % kMaxReferencesPerResponse == 0) outcome.references.emplace_back();
      v1::ReferenceColumns& refs = outcome.references.back();
      const EstimationEpoch& ep = estimator.epochs()[i];
      refs.add_time_ns(SessionTimeNs(ep.t_ns));
      const Eigen::Quaterniond q_ns = Canonical(ep.q_ns);
      refs.add_q_ns_w(q_ns.w());
      refs.add_q_ns_x(q_ns.x());
      refs.add_q_ns_y(q_ns.y());
      refs.add_q_ns_z(q_ns.z());
      const EulerZyx e = EulerFromQuaternion(q_ns);
      refs.add_roll_deg(e.roll * kRadToDeg);
      refs.add_pitch_deg(e.pitch * kRadToDeg);
      refs.add_yaw_deg(e.yaw * kRadToDeg);
      const Eigen::Quaterniond reference = Canonical(ep.q_ns * q_sg);
      refs.add_q_ng_reference_w(reference.w());
      refs.add_q_ng_reference_x(reference.x());
      refs.add_q_ng_reference_y(reference.y());
      refs.add_q_ng_reference_z(reference.z());
    }
  }
  if (batches_ % estimate_every_ != 0) return outcome;
  absl::StatusOr<Estimate> est = estimator.RunningEstimate();
  if (!est.ok()) return outcome;
  v1::RunningEstimate running;
  running.set_session_id(id_);
  EstimateToProto(*est, &running);
  VerdictToProto(live_->Judge(*est, std::nullopt), *est, &running);
  AddWarnings(warnings_.list(), running.mutable_warnings());
  running.mutable_epochs()->set_paired(static_cast<uint32_t>(estimator.epochs().size()));
  running.mutable_epochs()->set_unpaired(static_cast<uint32_t>(live_->unpaired()));
  *running.mutable_ame_after_deg() = StatisticsToProto(running_after_.Summarize());
  AddRecentErrorsLocked(&running);
  running.set_highest_sequence(sequence);
  running.set_stream_id(stream_id);
  latest_ = running;
  outcome.estimate = std::move(running);
  if (notify != nullptr) {
    for (const Watch& w : watchers_) notify->push_back(w.on_estimate);
    MaybeSnapshotLocked();
  }
  return outcome;
}

store::SessionSnapshot FlightSession::SnapshotLocked() const {
  store::SessionSnapshot snapshot;
  v1::Session& s = *snapshot.mutable_session();
  s.set_session_id(id_);
  *s.mutable_config() = config_;
  s.set_ihdst_samples(static_cast<uint32_t>(stored_.ihdst));
  s.set_ins_samples(static_cast<uint32_t>(stored_.ins));
  DescribeProgressLocked(&s);
  if (latest_) {
    *snapshot.mutable_estimate() = *latest_;
    snapshot.mutable_estimate()->clear_recent_errors();  // a live page's trace, not state
  }
  for (const auto& [stream, seq] : applied_) (*snapshot.mutable_highest_sequence())[stream] = seq;
  return snapshot;
}

// At most once a second a session: the snapshot is what a restart checks its replay against.
void FlightSession::MaybeSnapshotLocked() {
  const auto now = std::chrono::steady_clock::now();
  snapshot_pending_ = now - last_snapshot_ < kSnapshotEvery;
  if (snapshot_pending_) return;
  last_snapshot_ = now;
  // Nothing waits for this write: it holds the session only weakly (a copy the registry let go of
  // may be gone by the time the writer reaches it).
  queue_->Submit({.write = {.kind = StoreWrite::Kind::kSaveSnapshot,
                            .session_id = id_,
                            .bytes = SnapshotLocked().SerializeAsString(),
                            .lease_epoch = lease_.epoch()},
                  // A session deleted meanwhile: dropped here rather than failing its whole group.
                  .precheck = [self = weak_from_this(), id = id_]() -> absl::Status {
                    std::shared_ptr<FlightSession> s = self.lock();
                    if (s == nullptr) return absl::NotFoundError(absl::StrFormat("session %s is gone", id));
                    std::lock_guard<std::mutex> lock(s->mu_);
                    if (s->lifecycle_.deleted())
                      return absl::NotFoundError(absl::StrFormat("session %s is deleted", id));
                    return absl::OkStatus();
                  },
                  .committed =
                      [self = weak_from_this()](const absl::Status& status) {
                        if (std::shared_ptr<FlightSession> s = self.lock()) s->NoteCommit(status);
                      }});
}

void FlightSession::NoteCommit(const absl::Status& status) {
  if (status.ok() || !status.GetPayload(kLeaseLostPayload).has_value()) return;
  std::lock_guard<std::mutex> lock(mu_);
  lease_.Lose();
}

void FlightSession::FlushSnapshot() {
  std::lock_guard<std::mutex> lock(mu_);
  if (snapshot_pending_ && lifecycle_.takes_batches() && lease_.writes()) MaybeSnapshotLocked();
}

void FlightSession::StreamOpened() {
  std::lock_guard<std::mutex> lock(mu_);
  ++open_streams_;
}

void FlightSession::StreamClosed() {
  std::lock_guard<std::mutex> lock(mu_);
  if (--open_streams_ > 0 || lease_.epoch() == 0 || !lease_.writes() || lifecycle_.deleted()) return;
  if (snapshot_pending_ && !lifecycle_.finalized()) {
    last_snapshot_ = {};
    MaybeSnapshotLocked();
  }
  ReleaseLeaseLocked();
}

void FlightSession::ReleaseLeaseLocked() {
  // Dropped if a stream has opened here again before the writer reaches it.
  queue_->Submit({.write = {.kind = StoreWrite::Kind::kReleaseLease, .session_id = id_, .lease_epoch = lease_.epoch()},
                  .precheck = [self = weak_from_this(), id = id_]() -> absl::Status {
                    std::shared_ptr<FlightSession> s = self.lock();
                    if (s == nullptr) return absl::OkStatus();
                    std::lock_guard<std::mutex> lock(s->mu_);
                    if (s->open_streams_ > 0) {
                      return absl::FailedPreconditionError(absl::StrFormat("session %s is streaming again", id));
                    }
                    return absl::OkStatus();
                  }});
}

void FlightSession::BecomeFollower() {
  std::lock_guard<std::mutex> lock(mu_);
  lease_.Follow();
  observed_ = SnapshotLocked();
  StartLivePass();  // its epochs are of no more use here, nor the errors taken from them
  running_after_ = RunningAttitudeErrorStatistics();
  errors_seen_ = 0;
  recent_after_.clear();
}

absl::StatusOr<v1::RunningEstimate> FlightSession::Latest() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!latest_) return absl::FailedPreconditionError(absl::StrFormat("session %s has no estimate yet", id_));
  return *latest_;
}

int FlightSession::AddWatcher(Watcher on_estimate, WatchEnd on_end) {
  std::optional<v1::RunningEstimate> final_estimate;
  absl::Status ended;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!lifecycle_.deleted() && !summary_) {
      watchers_.push_back({next_watcher_, std::move(on_estimate), std::move(on_end)});
      return next_watcher_++;
    }
    if (lifecycle_.deleted()) {
      ended = absl::NotFoundError(absl::StrFormat("session %s was deleted", id_));
    } else {
      final_estimate = FinalEstimateLocked(*summary_);
    }
  }
  if (final_estimate) on_estimate(*final_estimate);
  on_end(ended);
  return 0;
}

void FlightSession::RemoveWatcher(int handle) {
  std::lock_guard<std::mutex> lock(mu_);
  std::erase_if(watchers_, [&](const Watch& w) { return w.handle == handle; });
}

void FlightSession::EndWatches(const absl::Status& status) {
  std::vector<Watch> ending;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ending.swap(watchers_);
  }
  for (const Watch& w : ending) w.on_end(status);
}

void FlightSession::EndWatchesWithSummary(const v1::AssessmentSummary& summary) {
  std::vector<Watch> ending;
  v1::RunningEstimate final_estimate;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ending.swap(watchers_);
    final_estimate = FinalEstimateLocked(summary);
    latest_ = final_estimate;
  }
  for (const Watch& w : ending) {
    w.on_estimate(final_estimate);
    w.on_end(absl::OkStatus());
  }
}

v1::RunningEstimate FlightSession::FinalEstimateLocked(const v1::AssessmentSummary& summary) const {
  v1::RunningEstimate e;
  e.set_session_id(id_);
  *e.mutable_epochs() = summary.epochs();
  *e.mutable_installation_error_deg() = summary.installation_error_deg();
  *e.mutable_installation_error_sigma_deg() = summary.installation_error_sigma_deg();
  *e.mutable_misalignment_error_deg() = summary.misalignment_error_deg();
  *e.mutable_misalignment_error_sigma_deg() = summary.misalignment_error_sigma_deg();
  e.set_time_offset_s(summary.time_offset_s());
  e.set_observability(summary.observability());
  *e.mutable_ame_after_deg() = summary.ame_after_deg();
  e.set_verdict(summary.verdict());
  *e.mutable_verdict_reasons() = summary.verdict_reasons();
  if (summary.has_fit_chi2_per_dof()) e.set_fit_chi2_per_dof(summary.fit_chi2_per_dof());
  *e.mutable_warnings() = summary.warnings();
  e.set_weakest_direction(summary.weakest_direction());
  if (summary.has_weakest_direction_sigma_deg())
    e.set_weakest_direction_sigma_deg(summary.weakest_direction_sigma_deg());
  e.set_observability_advice(summary.observability_advice());
  e.set_ins_error_model(summary.ins_error().model_used());
  e.set_first_epoch_utc(summary.first_epoch_utc());
  e.set_last_epoch_utc(summary.last_epoch_utc());
  if (latest_) {
    e.set_first_epoch_time_ns(latest_->first_epoch_time_ns());
    e.set_last_epoch_time_ns(latest_->last_epoch_time_ns());
    e.set_highest_sequence(latest_->highest_sequence());
    e.set_stream_id(latest_->stream_id());
  }
  e.set_final(true);
  return e;
}

void FlightSession::HoldLease(uint64_t epoch) {
  std::lock_guard<std::mutex> lock(mu_);
  lease_.Hold(epoch);
}

uint64_t FlightSession::lease_epoch() const {
  std::lock_guard<std::mutex> lock(mu_);
  return lease_.epoch();
}

bool FlightSession::lease_lost() const {
  std::lock_guard<std::mutex> lock(mu_);
  return lease_.role() == SessionLease::Role::kLeaseLost;
}

bool FlightSession::follower() const {
  std::lock_guard<std::mutex> lock(mu_);
  return lease_.role() == SessionLease::Role::kFollower;
}

bool FlightSession::streaming() const {
  std::lock_guard<std::mutex> lock(mu_);
  return open_streams_ > 0;
}

bool FlightSession::finalized() const {
  std::lock_guard<std::mutex> lock(mu_);
  return lifecycle_.finalized();
}

bool FlightSession::watched() const {
  std::lock_guard<std::mutex> lock(mu_);
  return !watchers_.empty();
}

absl::Status FlightSession::Observe(const StoredSession& stored) {
  store::SessionSnapshot snapshot;
  if (stored.snapshot && !snapshot.ParseFromString(*stored.snapshot)) {
    return absl::DataLossError(absl::StrFormat("session %s: its stored snapshot does not parse", id_));
  }
  std::optional<v1::AssessmentSummary> summary;
  if (stored.summary) {
    snapshot.mutable_session()->set_state(v1::SESSION_STATE_FINALIZED);
    if (!summary.emplace().ParseFromString(*stored.summary)) {
      return absl::DataLossError(absl::StrFormat("session %s: its stored summary does not parse", id_));
    }
  }
  std::vector<Watcher> notify;
  v1::RunningEstimate estimate;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (lease_.role() != SessionLease::Role::kFollower) return absl::OkStatus();
    if (summary) {
      // Finalised by the writer: what this copy's watchers get last.
      observed_ = std::move(snapshot);
      summary_ = summary;
      lifecycle_.Finalized();
    }
  }
  if (summary) {
    EndWatchesWithSummary(*summary);
    return absl::OkStatus();
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    // Two reads taken at different times may arrive out of order: never go back.
    const auto held = [](const store::SessionSnapshot& s) {
      return static_cast<uint64_t>(s.session().ihdst_samples()) + s.session().ins_samples();
    };
    if (held(snapshot) < held(observed_)) return absl::OkStatus();
    const bool fresh = snapshot.estimate().SerializeAsString() != observed_.estimate().SerializeAsString();
    observed_ = std::move(snapshot);
    if (!fresh || !observed_.has_estimate()) return absl::OkStatus();
    latest_ = estimate = observed_.estimate();
    for (const Watch& w : watchers_) notify.push_back(w.on_estimate);
  }
  for (const Watcher& w : notify) w(estimate);
  return absl::OkStatus();
}

void FlightSession::MarkDeleted(bool deleted) {
  std::lock_guard<std::mutex> lock(mu_);
  if (deleted) {
    lifecycle_.Delete();
  } else {
    lifecycle_.Undelete();
  }
}

absl::Status FlightSession::ReadStored(std::vector<IhdstSample>* ihdst, std::vector<InsSample>* ins,
                                      std::optional<bool>* ins_euler) const {
  return queue_->store()->ReadBatches(id_, [&](const StoredBatch& b) -> absl::Status {
    v1::SampleBatch batch;
    if (!batch.ParseFromString(b.payload)) {
      return absl::DataLossError(absl::StrFormat("session %s: stored batch %d does not parse", id_, b.sequence));
    }
    ASSIGN_OR_RETURN(std::vector<IhdstSample> i, IhdstFromProto(batch.ihdst(), time_scale_, "batch.ihdst", nullptr));
    ASSIGN_OR_RETURN(std::vector<InsSample> n, InsFromProto(batch.ins(), time_scale_, "batch.ins", nullptr));
    ihdst->insert(ihdst->end(), i.begin(), i.end());
    ins->insert(ins->end(), n.begin(), n.end());
    if (ins_euler != nullptr && !ins_euler->has_value() && !n.empty()) *ins_euler = batch.ins().roll_deg_size() > 0;
    return absl::OkStatus();
  });
}

// Stored samples into a pass, merged in time order on the IHDST clock (as the offline command
// reads its two files).
absl::Status FlightSession::FeedStored(FlightAssessment& pass, const std::vector<IhdstSample>& ihdst,
                                       const std::vector<InsSample>& ins) const {
  const int64_t offset_ns = std::llround(pass.pairing_time_offset_s() * 1e9);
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

absl::StatusOr<v1::AssessmentSummary> FlightSession::Finalize() {
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (lifecycle_.deleted()) return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id_));
    if (summary_) return *summary_;
    lifecycle_.BeginFinalizing();
    idle_.wait(lock, [&] { return in_flight_ == 0; });
  }
  const auto fail = [&](const absl::Status& s) {
    std::lock_guard<std::mutex> lock(mu_);
    lifecycle_.AbandonFinalizing();
    return s;
  };
  std::vector<IhdstSample> ihdst;
  std::vector<InsSample> ins;
  AssessmentOptions one_shot = options_;
  if (absl::Status s = ReadStored(&ihdst, &ins, &one_shot.ins_euler); !s.ok()) return fail(s);
  one_shot.estimator.refine_running = false;
  std::vector<EpochError> errors;
  absl::StatusOr<AssessmentResult> result = AssessFlight(
      one_shot, *provider_, [&](FlightAssessment& pass) { return FeedStored(pass, ihdst, ins); },
      [&](const EpochError& e) { errors.push_back(e); });
  if (!result.ok()) return fail(result.status());
  v1::AssessmentSummary summary;
  store::SessionSnapshot snapshot;
  {
    std::lock_guard<std::mutex> lock(mu_);
    Warnings merged = warnings_;
    merged.Merge(result->warnings);
    result->warnings = std::move(merged);
    summary = SummaryToProto(*result);
    summary.set_session_id(id_);
    summary.set_flight_id(config_.flight_id());
    snapshot = SnapshotLocked();
  }
  // The snapshot first (counts for the restarted server), then the summary, which finalises.
  for (StoreWrite w : {StoreWrite{.kind = StoreWrite::Kind::kSaveSnapshot,
                      .session_id = id_,
                      .bytes = snapshot.SerializeAsString(),
                      .lease_epoch = lease_.epoch()},
                       StoreWrite{.kind = StoreWrite::Kind::kSaveSummary,
                       .session_id = id_,
                       .bytes = summary.SerializeAsString(),
                       .lease_epoch = lease_.epoch()}}) {
    if (absl::Status s = queue_->CommitAndWait(std::move(w)); !s.ok()) {
      NoteCommit(s);
      return fail(s);
    }
  }
  std::unique_lock<std::mutex> lock(mu_);
  summary_ = summary;
  errors_ = std::move(errors);
  lifecycle_.Finalized();
  StartLivePass();  // the live pass is no longer needed: release its epochs
  // Nothing more is written: a shared store's lease goes at once rather than after --lease-s.
  if (lease_.epoch() > 0 && open_streams_ == 0) ReleaseLeaseLocked();
  lock.unlock();
  EndWatchesWithSummary(summary);
  return summary;
}

absl::StatusOr<v1::AssessmentSummary> FlightSession::Summary() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!summary_) return absl::FailedPreconditionError(absl::StrFormat("session %s is not finalised", id_));
  return *summary_;
}

absl::StatusOr<std::vector<EpochError>> FlightSession::AttitudeErrors() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!summary_) return absl::FailedPreconditionError(absl::StrFormat("session %s is not finalised", id_));
    if (errors_) return *errors_;
  }
  // A session finalised before a restart: assessed again from its stored samples, the same way.
  std::vector<IhdstSample> ihdst;
  std::vector<InsSample> ins;
  AssessmentOptions one_shot = options_;
  RETURN_IF_ERROR(ReadStored(&ihdst, &ins, &one_shot.ins_euler));
  one_shot.estimator.refine_running = false;
  std::vector<EpochError> errors;
  RETURN_IF_ERROR(AssessFlight(
                      one_shot, *provider_, [&](FlightAssessment& pass) { return FeedStored(pass, ihdst, ins); },
                      [&](const EpochError& e) { errors.push_back(e); })
                      .status());
  std::lock_guard<std::mutex> lock(mu_);
  errors_ = errors;
  return errors;
}

}  // namespace starref
