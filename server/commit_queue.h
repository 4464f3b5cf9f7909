// commit_queue.h — every write to the store goes through one queue: a writer thread takes what
// has gathered (from every session and stream: group commit), commits it in one transaction, and
// hands the outcomes, in submission order, to a completion thread. So the next group is being
// committed while the last one's batches are applied and acknowledged, and a batch is
// acknowledged only after its commit.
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

namespace starref {

struct CommitRequest {
  StoreWrite write;
  // Writer thread, just before the write joins a transaction: a non-OK status drops it (for a
  // batch validated against an earlier batch whose commit failed). May be empty.
  std::function<absl::Status()> precheck;
  // Writer thread, as soon as the write's outcome is known, in submission order. May be empty.
  std::function<void(const absl::Status&)> committed;
  // Completion thread, in submission order. May be empty.
  std::function<void(const absl::Status&)> done;
};

class CommitQueue {
 public:
  explicit CommitQueue(SessionStore* store, size_t max_group = 4096);
  ~CommitQueue();  // commits and completes everything submitted, then stops

  void Submit(CommitRequest request);
  // Returns once everything submitted before the call is committed and completed.
  void Flush();
  // Commits one request on the calling thread's behalf and waits for it (for unary calls).
  absl::Status CommitAndWait(StoreWrite write);

  SessionStore* store() const { return store_; }

 private:
  struct Outcome {
    std::function<void(const absl::Status&)> done;
    absl::Status status;
  };
  void WriterLoop();
  void CompletionLoop();

  SessionStore* store_;
  size_t max_group_;
  std::mutex mu_;
  std::condition_variable wake_writer_, wake_completer_, flushed_;
  std::deque<CommitRequest> pending_;
  std::deque<Outcome> outcomes_;
  uint64_t submitted_ = 0, completed_ = 0;
  bool stopping_ = false, writer_done_ = false;
  std::thread writer_, completer_;
};

}  // namespace starref

#endif  // STARREF_SERVER_COMMIT_QUEUE_H_
