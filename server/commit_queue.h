// commit_queue.h — every write to the store goes through one queue: a writer thread takes what
// has gathered (from every session and stream: group commit), commits it in one transaction, and
// hands the outcomes, in submission order, to a completion thread. So the next group is being
// committed while the last one's batches are applied and acknowledged, and a batch is
// acknowledged only after its commit.
//
// A store whose commits never block (memory) needs no overlap: a write submitted with
// SubmitDeferred is then committed and completed by the submitting thread itself in RunPending,
// unless another thread is committing (which then takes it along): a thread hand-off (a futex
// wake and a context switch) can cost as much as applying a batch.
//
// When a group fails, each of its writes is tried again alone, so that one session's failure
// (a deleted session, an oversized batch on a nearly full disk) does not fail the others.
#ifndef STARREF_SERVER_COMMIT_QUEUE_H_
#define STARREF_SERVER_COMMIT_QUEUE_H_

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "server/session_store.h"
#include "server/store_health.h"

namespace starref {

struct CommitRequest {
  StoreWrite write;
  // Writer thread, just before the write joins a transaction: a non-OK status drops it (for a
  // batch validated against an earlier batch whose commit failed). May be empty.
  std::function<absl::Status()> precheck;
  // The committing thread (the writer, or the submitter when the store does not block), as soon
  // as the write's outcome is known, in submission order. May be empty.
  std::function<void(const absl::Status&)> committed;
  // Completion thread (or the committing thread, when nothing is to be overlapped), in submission
  // order, one at a time. May be empty; must not wait for the queue (Flush, CommitAndWait).
  std::function<void(const absl::Status&)> done;
};

class CommitQueue {
 public:
  explicit CommitQueue(SessionStore* store, size_t max_group = 4096);
  ~CommitQueue();  // commits and completes everything submitted, then stops

  void Submit(CommitRequest request);
  // The same, except that when the store's commits do not block the writer thread is not woken:
  // the caller must then call RunPending, holding no lock that the request's callbacks take.
  void SubmitDeferred(CommitRequest request);
  // Commits and completes what is pending on the calling thread, unless another thread is
  // committing (it takes what is pending along) or nothing is.
  void RunPending();
  // Returns once everything submitted before the call is committed and completed.
  void Flush();
  // Commits one request on the calling thread's behalf and waits for it (for unary calls).
  absl::Status CommitAndWait(StoreWrite write);

  SessionStore* store() const { return store_; }
  // Whether the store's commits succeed now (store_health.h).
  const StoreHealth& health() const { return health_; }

 private:
  struct Outcome {
    std::function<void(const absl::Status&)> done;
    absl::Status status;
  };
  void WriterLoop();
  void CompletionLoop();
  // One group: precheck, commit (each write alone if the group fails), committed callbacks; then
  // completes it here or hands it to the completion thread. Called by the one committing thread.
  void CommitGroup(std::vector<CommitRequest>& group);
  // Takes up to max_group_ pending requests; under mu_.
  void TakeGroupLocked(std::vector<CommitRequest>& group);

  SessionStore* store_;
  StoreHealth health_;
  const bool callers_commit_;  // the store's commits do not block: submitters commit (RunPending)
  size_t max_group_;
  std::mutex mu_;
  std::condition_variable wake_writer_, wake_completer_, flushed_;
  std::deque<CommitRequest> pending_;
  std::deque<Outcome> outcomes_;
  uint64_t submitted_ = 0, completed_ = 0;
  bool stopping_ = false, writer_done_ = false;
  bool committing_ = false;      // a thread (the writer or a caller) is in CommitGroup
  bool completer_busy_ = false;  // the completion thread runs outcomes it took
  std::thread writer_, completer_;
};

}  // namespace starref

#endif  // STARREF_SERVER_COMMIT_QUEUE_H_
