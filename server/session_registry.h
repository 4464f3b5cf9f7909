// session_registry.h — the server's sessions by id, with a limit on how many may exist. Creating
// and deleting a session is committed to the store before it is answered; Recover brings back
// every stored session at start-up.
#ifndef STARREF_SERVER_SESSION_REGISTRY_H_
#define STARREF_SERVER_SESSION_REGISTRY_H_

#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "server/commit_queue.h"
#include "server/flight_session.h"

namespace starref {

struct RecoveryReport {
  size_t sessions = 0, active = 0, finalized = 0;
  uint64_t samples = 0;  // replayed into active sessions
  double seconds = 0;
};

// On a shared store (several servers, one PostgreSQL) a session is loaded when asked for: to be
// read, as a follower copy that shows the stored snapshot (kept fresh every half second while it
// is watched); to be written, by taking its lease and replaying its stored batches.
class SessionRegistry {
 public:
  SessionRegistry(CommitQueue* queue, size_t max_sessions, const EopTable* server_table,
                  size_t max_session_samples = FlightSession::kDefaultMaxSamples);
  ~SessionRegistry();

  // Every stored session, replayed on `threads` threads. An error names the session and the
  // store: the server then refuses to start rather than serve a partial state.
  absl::StatusOr<RecoveryReport> Recover(int threads);

  // RESOURCE_EXHAUSTED at the limit; INVALID_ARGUMENT for a bad configuration; the store's
  // error if the commit fails.
  // `max_owned` > 0: RESOURCE_EXHAUSTED when config.owner() already holds that many sessions.
  // `request_id` (an idempotency key, may be empty): the session's id is derived from it and the
  // owner, so that the same create again — retried, concurrent, after a restart or on another
  // server of a shared store — answers the session the first one created; ALREADY_EXISTS if that
  // one has another configuration.
  absl::StatusOr<std::shared_ptr<FlightSession>> Create(const v1::SessionConfig& config, size_t max_owned = 0,
                                                        const std::string& request_id = "");
  // To read: NOT_FOUND naming the id.
  absl::StatusOr<std::shared_ptr<FlightSession>> Get(const std::string& id);
  // To write (stream, finalise, delete): on a shared store, this server's copy under its lease,
  // taken over (UNAVAILABLE with a retry hint while another server's lease runs) when needed.
  absl::StatusOr<std::shared_ptr<FlightSession>> Lease(const std::string& id);
  absl::Status Delete(const std::string& id);
  // Sessions in id order after `after` (exclusive), at most `limit`.
  absl::StatusOr<std::vector<std::shared_ptr<FlightSession>>> List(const std::string& after, size_t limit);

  CommitQueue* queue() const { return queue_; }
  // The sessions held, by state name ("active", "finalized"), for the metrics.
  std::map<std::string, double> CountByState() const;

  // Ends the shared-store sync (at shutdown, before the last commits and the release of leases,
  // which it could otherwise renew).
  void StopSync();

 private:
  // Shared stores: a follower copy of a stored session, or this server's own if it holds the lease.
  absl::StatusOr<std::shared_ptr<FlightSession>> FollowLocked(const StoredSession& stored);
  // Shared stores, every half second: watched follower copies read the store again; this server's
  // sessions store an estimate that waits for its snapshot.
  void SyncLoop();

  CommitQueue* queue_;
  const bool shared_;
  std::map<std::string, std::shared_ptr<std::mutex>> takeover_mu_;  // per session, under mu_
  mutable std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::vector<std::weak_ptr<FlightSession>> followed_;  // follower copies, polled while watched
  std::thread sync_thread_;
  size_t max_sessions_;
  const EopTable* server_table_;
  size_t max_session_samples_;
  std::map<std::string, std::shared_ptr<FlightSession>> sessions_;
  size_t creating_ = 0;                   // created, not yet committed
  std::set<std::string> creating_keyed_;  // ids from a request_id among them
  std::condition_variable keyed_created_;
  uint64_t counter_ = 0;
};

}  // namespace starref

#endif  // STARREF_SERVER_SESSION_REGISTRY_H_
