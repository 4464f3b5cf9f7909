// flight_session.h — one flight's live state in the server: its configuration, what it has
// accepted and what its store holds, a live pass of the core pipeline for running estimates, and
// the summary once finalised. The samples themselves live in the store (so that the final
// assessment, time-offset re-pairing included, reads back exactly what was acknowledged).
//
// A batch goes Submit (checked against what the session accepted so far, decoded) → the commit
// queue (durable) → Apply (the live pass; the acknowledgement). If a commit fails, the session
// forgets what it had accepted beyond what is stored, and the streams that were open must
// reconnect and resume from the stored sequence. Thread-safe.
#ifndef STARREF_SERVER_FLIGHT_SESSION_H_
#define STARREF_SERVER_FLIGHT_SESSION_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/flight_assessment.h"
#include "proto/translation.h"
#include "server/commit_queue.h"
#include "server/session_state.h"
#include "starref/store/snapshot.pb.h"
#include "starref/v1/starref.pb.h"

namespace starref {

struct BatchOutcome {
  uint64_t highest_sequence = 0;                // the stream's highest stored batch
  bool duplicate = false;                       // already held: acknowledged, not applied again
  std::optional<v1::RunningEstimate> estimate;  // when the cadence says so
  // On request: the batch's epochs, in parts of at most kMaxReferencesPerResponse (none: no epoch).
  std::vector<v1::ReferenceColumns> references;
};

// What a stream learns when it opens: where to resume, and the session's generation (which a
// failed commit advances, so that streams opened before it stop).
struct StreamAttachment {
  uint64_t highest_sequence = 0;
  uint64_t generation = 0;
};

class FlightSession : public std::enable_shared_from_this<FlightSession> {
 public:
  // Validates the configuration; errors name the field. The session is not stored yet: the
  // registry commits it. `max_samples` bounds what the session holds (IHDST and INS together).
  static absl::StatusOr<std::unique_ptr<FlightSession>> Create(std::string id, const v1::SessionConfig& config,
                                                               const EopTable* server_table, CommitQueue* queue,
                                                               size_t max_samples = kDefaultMaxSamples);
  // A stored session, as it was: a finalised one from its summary, an active one by replaying
  // its stored batches through the live pass (exactly the estimate it had).
  // `follow` (a shared store, the session written by another server): an active session is not
  // replayed; it shows its stored snapshot, and Observe keeps it up to date.
  static absl::StatusOr<std::unique_ptr<FlightSession>> Restore(const StoredSession& stored,
                                                                const EopTable* server_table, CommitQueue* queue,
                                                                size_t max_samples = kDefaultMaxSamples,
                                                                bool follow = false);
  static constexpr size_t kDefaultMaxSamples = 20'000'000;  // a 10 h flight at 400 Hz + 25 Hz

  const std::string& id() const { return id_; }
  const v1::SessionConfig& config() const { return config_; }
  v1::Session Describe() const;

  StreamAttachment Attach(const std::string& stream_id) const;

  // Checks a batch as a whole — every sample's fields, order against what the session accepted,
  // Earth orientation — and, if good, queues it for commit; `done` is then called once, from the
  // commit queue's completion thread, after the batch is durable and applied (or with the
  // commit's error). Within a stream a batch's sequence is the next one (the highest accepted + 1)
  // or one already accepted, which is acknowledged and not applied again; any other is refused
  // with FAILED_PRECONDITION naming the expected sequence, so that an acknowledgement of N always
  // means batches 1…N. Errors returned here leave the session unchanged.
  using BatchDone = std::function<void(absl::StatusOr<BatchOutcome>)>;
  absl::Status Submit(const std::string& stream_id, uint64_t generation, const v1::SampleBatch& batch,
                      bool want_references, BatchDone done);

  // Stores the latest running estimate if a newer one than the stored snapshot waits (snapshots
  // are written at most once a second): what servers that follow this session show.
  void FlushSnapshot();

  // A sample stream of this session opens and closes here. When the last one closes, a shared
  // store's lease is given up (after the latest estimate is stored), so that the next writer, on
  // whichever server, starts at once: a lease is held while a stream is open.
  void StreamOpened();
  void StreamClosed();

  // The latest running estimate; FailedPrecondition before any epoch was paired.
  absl::StatusOr<v1::RunningEstimate> Latest() const;

  // `on_estimate` is called with every new running estimate (from the completion thread) and
  // `on_end` once the watch has nothing more to tell: OK after the final estimate (the summary's,
  // RunningEstimate.final) once the session is finalised, NOT_FOUND once it is deleted. A session
  // finalised or deleted already tells at once. Returns a handle for RemoveWatcher.
  using Watcher = std::function<void(const v1::RunningEstimate&)>;
  using WatchEnd = std::function<void(const absl::Status&)>;
  int AddWatcher(Watcher on_estimate, WatchEnd on_end);
  void RemoveWatcher(int handle);
  // The registry has deleted the session (committed): its watches end with NOT_FOUND.
  void EndWatches(const absl::Status& status);

  // Ends ingest: waits for the batches in flight, assesses the flight over every stored sample
  // and stores the summary (idempotent).
  absl::StatusOr<v1::AssessmentSummary> Finalize();
  // FailedPrecondition until finalised.
  absl::StatusOr<v1::AssessmentSummary> Summary() const;
  absl::StatusOr<std::vector<EpochError>> AttitudeErrors();
  TimeScale time_scale() const { return time_scale_; }

  // Shared stores: this server writes the session under lease `epoch` (every write carries it).
  void HoldLease(uint64_t epoch);
  uint64_t lease_epoch() const;
  // A write was refused because another server took the lease: this copy writes no more.
  bool lease_lost() const;
  // A copy that follows another server's writes (Restore with `follow`).
  bool follower() const;
  bool streaming() const;  // a sample stream is open here
  bool watched() const;
  bool finalized() const;
  // A follower: the stored state, read again; watchers get its estimate when it is new.
  absl::Status Observe(const StoredSession& stored);
  // This server's copy, idle, whose lease another server has taken: from now on it follows the
  // store (its watchers included) and writes nothing.
  void BecomeFollower();

  // The registry deletes it: nothing more is accepted (NOT_FOUND) and queued batches are dropped.
  // False again if the deletion could not be committed.
  void MarkDeleted(bool deleted);

 private:
  // What the session has taken in, per kind and per stream: the base of the next batch's checks.
  struct Tail {
    std::optional<TaiTime> first, last_ihdst, last_ins;
    size_t ihdst = 0, ins = 0;
    std::map<std::string, uint64_t> highest;  // per stream
    uint64_t Highest(const std::string& stream) const;
  };
  struct Decoded {
    std::vector<IhdstSample> ihdst;
    std::vector<InsSample> ins;
    Warnings warnings;
  };

  FlightSession() = default;
  void StartLivePass();
  // Why Submit takes no batch now (deleted, finalised, a stale stream, another server writing).
  absl::Status RefusalLocked(const std::string& stream_id, uint64_t generation) const;
  // The commit request of a batch already held (acknowledged, not applied again) and of a new
  // one (checked and decoded here, applied once durable).
  CommitRequest HeldBatchLocked(const std::string& stream_id, uint64_t seq, BatchDone done);
  absl::StatusOr<CommitRequest> NewBatchLocked(const std::string& stream_id, uint64_t generation,
                                               const v1::SampleBatch& batch, bool want_references, BatchDone done);
  // A batch's callbacks are done with it (under mu_): Finalize may proceed when none is left.
  void BatchFinished();
  // The checks of Submit against `tail`; advances it on success.
  absl::StatusOr<Decoded> CheckLocked(const v1::SampleBatch& batch, Tail& tail) const;
  BatchOutcome ApplyLocked(const std::string& stream_id, uint64_t sequence, Decoded& decoded, bool want_references,
                           std::vector<Watcher>* notify);
  void MaybeSnapshotLocked();
  // The summary as the last estimate a watch gets.
  v1::RunningEstimate FinalEstimateLocked(const v1::AssessmentSummary& summary) const;
  // Describe() but the fields every answer carries (the server's version, the Earth orientation's
  // source).
  v1::Session DescribeLocked() const;
  // A TAI instant as the session's time_ns.
  int64_t SessionTimeNs(int64_t tai_ns) const;
  // The epochs' span and the recent per-epoch errors, into a running estimate about to be sent.
  void AddRecentErrorsLocked(v1::RunningEstimate* running);
  // The span of the paired epochs, the verdict and the observability so far.
  void DescribeProgressLocked(v1::Session* s) const;
  // Finalised: every watch gets the final estimate and ends with OK (called without mu_).
  void EndWatchesWithSummary(const v1::AssessmentSummary& summary);
  // A write's outcome: a lease lost to another server stops this copy's writes.
  void NoteCommit(const absl::Status& status);
  void ReleaseLeaseLocked();
  store::SessionSnapshot SnapshotLocked() const;
  absl::Status FeedStored(FlightAssessment& pass, const std::vector<IhdstSample>& ihdst,
                          const std::vector<InsSample>& ins) const;
  // The stored samples; `ins_euler` (optional) learns whether the INS gave Euler angles.
  absl::Status ReadStored(std::vector<IhdstSample>* ihdst, std::vector<InsSample>* ins,
                          std::optional<bool>* ins_euler = nullptr) const;
  // UNAVAILABLE for a stream opened before the last failed commit, with that failure's cause.
  absl::Status StaleStreamLocked(const std::string& stream_id) const;

  mutable std::mutex mu_;
  std::condition_variable idle_;  // no batch in flight
  CommitQueue* queue_ = nullptr;
  std::string id_;
  v1::SessionConfig config_;
  AssessmentOptions options_;
  TimeScale time_scale_ = TimeScale::kGps;
  SessionEarthOrientation eop_;
  std::optional<EarthOrientationProvider> provider_;
  uint32_t estimate_every_ = 1;
  size_t max_samples_ = kDefaultMaxSamples;

  Tail accepted_, stored_;
  uint64_t generation_ = 0;
  absl::Status last_commit_failure_;  // why generation_ last moved on
  size_t in_flight_ = 0;
  std::map<std::string, uint64_t> applied_;  // per stream
  uint64_t batches_ = 0;
  Warnings warnings_;
  std::unique_ptr<FlightAssessment> live_;
  std::optional<v1::RunningEstimate> latest_;
  RunningAttitudeErrorStatistics running_after_;  // AME of each epoch at the estimate when it arrived
  // The same errors (TAI ns, after compensation) of the epochs since the last estimate sent: a
  // few evenly spaced go with the next one, for a live page's trace.
  static constexpr size_t kRecentErrorsPerEstimate = 64;
  static constexpr size_t kMaxRecentErrorsHeld = 65536;
  struct RecentError {
    int64_t tai_ns;
    EulerZyx after_rad;
  };
  std::vector<RecentError> recent_after_;
  size_t errors_seen_ = 0;
  std::chrono::steady_clock::time_point last_snapshot_{};
  bool snapshot_pending_ = false;  // an estimate newer than the last snapshot
  int open_streams_ = 0;
  struct Watch {
    int handle;
    Watcher on_estimate;
    WatchEnd on_end;
  };
  std::vector<Watch> watchers_;
  int next_watcher_ = 1;
  SessionLifecycle lifecycle_;
  SessionLease lease_;
  store::SessionSnapshot observed_;  // a follower's view: the stored snapshot
  std::optional<v1::AssessmentSummary> summary_;
  std::optional<v1::Session> final_description_;
  std::optional<std::vector<EpochError>> errors_;
};

}  // namespace starref

#endif  // STARREF_SERVER_FLIGHT_SESSION_H_
