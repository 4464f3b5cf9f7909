#include "server/commit_queue.h"

#include <chrono>

#include "server/metrics.h"

#include <pthread.h>

#include <future>

namespace starref {
namespace {

constexpr int kCallerGroups = 4;
constexpr size_t kCallerWrites = 256;

}  // namespace

CommitQueue::CommitQueue(SessionStore* store, size_t max_group)
    : store_(store), callers_commit_(!store->commit_may_block()), max_group_(max_group) {
  // Named, so that top -H and perf tell them apart from gRPC's threads.
  writer_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "commit-writer");
    WriterLoop();
  });
  completer_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "commit-complete");
    CompletionLoop();
  });
}

CommitQueue::~CommitQueue() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_writer_.notify_all();
  writer_.join();
  completer_.join();
}

void CommitQueue::Submit(CommitRequest request) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    pending_.push_back(std::move(request));
    ++submitted_;
  }
  wake_writer_.notify_one();
}

void CommitQueue::SubmitDeferred(CommitRequest request) {
  if (!callers_commit_) {
    Submit(std::move(request));
    return;
  }
  std::lock_guard<std::mutex> lock(mu_);
  pending_.push_back(std::move(request));
  ++submitted_;
}

void CommitQueue::RunPending() {
  if (!callers_commit_) return;  // SubmitDeferred woke the writer thread
  std::vector<CommitRequest> group;
  std::unique_lock<std::mutex> lock(mu_);
  if (committing_ || pending_.empty()) return;  // the committing thread takes it along
  committing_ = true;
  // A few groups and writes at most (its own write is in the first): under many streams, what
  // keeps coming is left to the writer thread, and the caller's own stream reads on.
  size_t taken = 0;
  for (int round = 0; round < kCallerGroups && taken < kCallerWrites && !pending_.empty(); ++round) {
    TakeGroupLocked(group);
    taken += group.size();
    lock.unlock();
    CommitGroup(group);
    lock.lock();
  }
  committing_ = false;
  // Woken under the lock: once committing_ is clear a stopping writer may exit and the queue go.
  if (stopping_ || !pending_.empty()) wake_writer_.notify_one();
}

void CommitQueue::Flush() {
  std::unique_lock<std::mutex> lock(mu_);
  const uint64_t target = submitted_;
  flushed_.wait(lock, [&] { return completed_ >= target; });
}

absl::Status CommitQueue::CommitAndWait(StoreWrite write) {
  std::promise<absl::Status> promise;
  std::future<absl::Status> result = promise.get_future();
  Submit({.write = std::move(write), .committed = [&promise](const absl::Status& s) { promise.set_value(s); }});
  return result.get();
}

void CommitQueue::TakeGroupLocked(std::vector<CommitRequest>& group) {
  group.clear();
  while (!pending_.empty() && group.size() < max_group_) {
    group.push_back(std::move(pending_.front()));
    pending_.pop_front();
  }
}

void CommitQueue::WriterLoop() {
  std::vector<CommitRequest> group;
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      wake_writer_.wait(lock, [&] { return !committing_ && (stopping_ || !pending_.empty()); });
      if (pending_.empty()) break;  // stopping, and everything is written
      TakeGroupLocked(group);
      committing_ = true;
    }
    CommitGroup(group);
    std::lock_guard<std::mutex> lock(mu_);
    committing_ = false;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    writer_done_ = true;
  }
  wake_completer_.notify_one();
}

void CommitQueue::CommitGroup(std::vector<CommitRequest>& group) {
  // One transaction for the group; the writes move into it and back out afterwards.
  std::vector<absl::Status> statuses(group.size(), absl::OkStatus());
  std::vector<StoreWrite> writes;
  std::vector<size_t> in_transaction;
  for (size_t i = 0; i < group.size(); ++i) {
    if (group[i].precheck) statuses[i] = group[i].precheck();
    if (statuses[i].ok()) {
      in_transaction.push_back(i);
      writes.push_back(std::move(group[i].write));
    }
  }
  const auto started = std::chrono::steady_clock::now();
  absl::Status all = writes.empty() ? absl::OkStatus() : store_->Commit(writes);
  if (!writes.empty()) health_.Observe(all);
  if (Metrics* m = Metrics::Installed(); m != nullptr && !writes.empty()) {
    m->Committed(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
  }
  for (size_t k = 0; k < in_transaction.size(); ++k) group[in_transaction[k]].write = std::move(writes[k]);
  if (all.ok()) {
    for (size_t i = 0; i < group.size(); ++i) {
      if (group[i].committed) group[i].committed(statuses[i]);
    }
  } else if (in_transaction.size() == 1) {
    statuses[in_transaction[0]] = all;
    for (size_t i = 0; i < group.size(); ++i) {
      if (group[i].committed) group[i].committed(statuses[i]);
    }
  } else {
    // Alone, in order; a failure is seen by the prechecks of the writes after it.
    for (size_t i = 0; i < group.size(); ++i) {
      if (statuses[i].ok() && group[i].precheck) statuses[i] = group[i].precheck();
      if (statuses[i].ok()) {
        statuses[i] = store_->Commit({&group[i].write, 1});
        health_.Observe(statuses[i]);
      }
      if (group[i].committed) group[i].committed(statuses[i]);
    }
  }
  // A commit that blocks is worth overlapping with the completions; one that does not is not
  // worth a hand-off, as long as the completion thread has nothing earlier left (the order).
  bool complete_here = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    complete_here = callers_commit_ && outcomes_.empty() && !completer_busy_;
    if (!complete_here) {
      for (size_t i = 0; i < group.size(); ++i) outcomes_.push_back({std::move(group[i].done), statuses[i]});
    }
  }
  if (!complete_here) {
    wake_completer_.notify_one();
    return;
  }
  for (size_t i = 0; i < group.size(); ++i) {
    if (group[i].done) group[i].done(statuses[i]);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    completed_ += group.size();
  }
  flushed_.notify_all();
}

void CommitQueue::CompletionLoop() {
  std::deque<Outcome> batch;
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      wake_completer_.wait(lock, [&] { return writer_done_ || !outcomes_.empty(); });
      if (outcomes_.empty()) break;
      batch.swap(outcomes_);
      completer_busy_ = true;
    }
    for (Outcome& o : batch) {
      if (o.done) o.done(o.status);
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      completed_ += batch.size();
      completer_busy_ = false;
    }
    batch.clear();
    flushed_.notify_all();
  }
}

}  // namespace starref
