#include "server/commit_queue.h"

#include <future>

namespace starref {

CommitQueue::CommitQueue(SessionStore* store, size_t max_group) : store_(store), max_group_(max_group) {
  writer_ = std::thread([this] { WriterLoop(); });
  completer_ = std::thread([this] { CompletionLoop(); });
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

void CommitQueue::WriterLoop() {
  std::vector<CommitRequest> group;
  std::vector<StoreWrite> writes;
  std::vector<absl::Status> statuses;
  while (true) {
    group.clear();
    {
      std::unique_lock<std::mutex> lock(mu_);
      wake_writer_.wait(lock, [&] { return stopping_ || !pending_.empty(); });
      if (pending_.empty()) break;  // stopping, and everything is written
      while (!pending_.empty() && group.size() < max_group_) {
        group.push_back(std::move(pending_.front()));
        pending_.pop_front();
      }
    }
    // One transaction for the group; the writes move into it and back out afterwards.
    statuses.assign(group.size(), absl::OkStatus());
    writes.clear();
    std::vector<size_t> in_transaction;
    for (size_t i = 0; i < group.size(); ++i) {
      if (group[i].precheck) statuses[i] = group[i].precheck();
      if (statuses[i].ok()) {
        in_transaction.push_back(i);
        writes.push_back(std::move(group[i].write));
      }
    }
    absl::Status all = writes.empty() ? absl::OkStatus() : store_->Commit(writes);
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
        if (statuses[i].ok()) statuses[i] = store_->Commit({&group[i].write, 1});
        if (group[i].committed) group[i].committed(statuses[i]);
      }
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (size_t i = 0; i < group.size(); ++i) outcomes_.push_back({std::move(group[i].done), statuses[i]});
    }
    wake_completer_.notify_one();
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    writer_done_ = true;
  }
  wake_completer_.notify_one();
}

void CommitQueue::CompletionLoop() {
  std::deque<Outcome> batch;
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      wake_completer_.wait(lock, [&] { return writer_done_ || !outcomes_.empty(); });
      if (outcomes_.empty()) break;
      batch.swap(outcomes_);
    }
    for (Outcome& o : batch) {
      if (o.done) o.done(o.status);
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      completed_ += batch.size();
    }
    batch.clear();
    flushed_.notify_all();
  }
}

}  // namespace starref
