// The commit queue's promises: every write's callbacks run once, `committed` before `done`, in
// submission order across sessions and threads; a store whose commits do not block is committed
// and completed on the submitting thread; one that may block, on the writer thread; a failing
// write fails alone; a `done` may submit again.
#include "server/commit_queue.h"

#include <atomic>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "server/memory_store.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;

using Kind = StoreWrite::Kind;

// The memory engine, declared blocking: the queue then hands its writes to the writer thread.
class BlockingStore final : public SessionStore {
 public:
  absl::Status Commit(absl::Span<const StoreWrite> writes) override { return inner_.Commit(writes); }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override { return inner_.LoadSessions(); }
  absl::Status ReadBatches(const std::string& id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override {
    return inner_.ReadBatches(id, visit);
  }
  std::string Describe() const override { return "blocking"; }

 private:
  MemorySessionStore inner_;
};

StoreWrite Append(const std::string& id, uint64_t seq) {
  return {.kind = Kind::kAppendBatch, .session_id = id, .sequence = seq, .bytes = absl::StrCat(id, "/", seq)};
}

size_t StoredBatches(SessionStore& store, const std::string& id) {
  size_t n = 0;
  EXPECT_TRUE(store
                  .ReadBatches(id,
                               [&](const StoredBatch&) {
                                 ++n;
                                 return absl::OkStatus();
                               })
                  .ok());
  return n;
}

TEST(CommitQueue, ANonBlockingStoreIsCommittedAndCompletedOnTheSubmittingThread) {
  MemorySessionStore store;
  // Created past the queue, so that its writer thread is surely idle.
  ASSERT_THAT(store.Commit({{.kind = Kind::kCreateSession, .session_id = "s"}}), IsOk());
  CommitQueue queue(&store);
  std::thread::id committed_on, done_on;
  bool done = false;
  queue.SubmitDeferred({.write = Append("s", 1),
                        .committed =
                            [&](const absl::Status& s) {
                              EXPECT_THAT(s, IsOk());
                              committed_on = std::this_thread::get_id();
                            },
                        .done =
                            [&](const absl::Status& s) {
                              EXPECT_THAT(s, IsOk());
                              done_on = std::this_thread::get_id();
                              done = true;
                            }});
  queue.RunPending();
  EXPECT_TRUE(done) << "RunPending returned before the write was completed";
  EXPECT_EQ(committed_on, std::this_thread::get_id());
  EXPECT_EQ(done_on, std::this_thread::get_id());
  EXPECT_EQ(StoredBatches(store, "s"), 1u);
}

TEST(CommitQueue, ABlockingStoreIsCommittedByTheWriterThread) {
  BlockingStore store;
  CommitQueue queue(&store);
  ASSERT_THAT(queue.CommitAndWait({.kind = Kind::kCreateSession, .session_id = "s"}), IsOk());
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<bool> done{false};
  std::thread::id done_on;
  // Many writes, each followed at once by RunPending (as a gRPC thread does): none may be
  // committed here, where a commit would block the caller on a disk or a network.
  std::atomic<int> committed_here{0};
  for (uint64_t seq = 1; seq <= 200; ++seq) {
    queue.SubmitDeferred({.write = Append("s", seq), .committed = [&](const absl::Status&) {
                            if (std::this_thread::get_id() == caller) ++committed_here;
                          }});
    queue.RunPending();
  }
  queue.SubmitDeferred({.write = Append("s", 201), .done = [&](const absl::Status& s) {
                          EXPECT_THAT(s, IsOk());
                          done_on = std::this_thread::get_id();
                          done = true;
                        }});
  queue.RunPending();  // nothing to run here: the writer thread has it
  queue.Flush();
  EXPECT_TRUE(done);
  EXPECT_EQ(committed_here, 0);
  EXPECT_NE(done_on, std::this_thread::get_id());
  EXPECT_EQ(StoredBatches(store, "s"), 201u);
}

// Four threads submit to their own sessions at once; each session's writes must complete in the
// order submitted, each once, committed before done, whichever thread commits.
void SubmittersKeepTheirOrder(SessionStore& store) {
  CommitQueue queue(&store, 16);  // small groups: many hand-overs between committing threads
  constexpr int kThreads = 4, kWrites = 2000;
  for (int t = 0; t < kThreads; ++t) {
    ASSERT_THAT(queue.CommitAndWait({.kind = Kind::kCreateSession, .session_id = absl::StrCat("s", t)}), IsOk());
  }
  std::mutex mu;
  std::map<int, std::vector<uint64_t>> completed;
  std::map<int, uint64_t> last_committed;
  std::atomic<int> out_of_order_commits{0}, done_before_commit{0}, failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (uint64_t seq = 1; seq <= kWrites; ++seq) {
        queue.SubmitDeferred({.write = Append(absl::StrCat("s", t), seq),
                              .committed =
                                  [&, t, seq](const absl::Status& s) {
                                    if (!s.ok()) ++failures;
                                    std::lock_guard<std::mutex> lock(mu);
                                    if (last_committed[t] + 1 != seq) ++out_of_order_commits;
                                    last_committed[t] = seq;
                                  },
                              .done =
                                  [&, t, seq](const absl::Status& s) {
                                    if (!s.ok()) ++failures;
                                    std::lock_guard<std::mutex> lock(mu);
                                    if (last_committed[t] < seq) ++done_before_commit;
                                    completed[t].push_back(seq);
                                  }});
        queue.RunPending();
      }
    });
  }
  for (std::thread& th : threads) th.join();
  queue.Flush();
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(out_of_order_commits, 0);
  EXPECT_EQ(done_before_commit, 0);
  for (int t = 0; t < kThreads; ++t) {
    ASSERT_EQ(completed[t].size(), static_cast<size_t>(kWrites)) << "session s" << t;
    for (int k = 0; k < kWrites; ++k) ASSERT_EQ(completed[t][k], static_cast<uint64_t>(k + 1)) << "session s" << t;
    EXPECT_EQ(StoredBatches(store, absl::StrCat("s", t)), static_cast<size_t>(kWrites));
  }
}

TEST(CommitQueue, ConcurrentSubmittersCompleteInOrderOnANonBlockingStore) {
  MemorySessionStore store;
  SubmittersKeepTheirOrder(store);
}

TEST(CommitQueue, ConcurrentSubmittersCompleteInOrderOnABlockingStore) {
  BlockingStore store;
  SubmittersKeepTheirOrder(store);
}

TEST(CommitQueue, AFailingWriteFailsAloneAndADoneMaySubmitAgain) {
  MemorySessionStore store;
  ASSERT_THAT(store.Commit({{.kind = Kind::kCreateSession, .session_id = "s"}}), IsOk());
  CommitQueue queue(&store);
  std::vector<absl::Status> outcomes(3);
  bool chained = false;
  // One group: a good write, one to an unknown session, another good one whose done submits more.
  queue.SubmitDeferred({.write = Append("s", 1), .done = [&](const absl::Status& s) { outcomes[0] = s; }});
  queue.SubmitDeferred({.write = Append("nobody", 1), .done = [&](const absl::Status& s) { outcomes[1] = s; }});
  queue.SubmitDeferred({.write = Append("s", 2), .done = [&](const absl::Status& s) {
                          outcomes[2] = s;
                          queue.SubmitDeferred({.write = Append("s", 3),
                                                .done = [&](const absl::Status& again) { chained = again.ok(); }});
                          queue.RunPending();  // the committing thread (this one) takes it along
                        }});
  queue.RunPending();
  queue.Flush();
  EXPECT_THAT(outcomes[0], IsOk());
  EXPECT_EQ(outcomes[1].code(), absl::StatusCode::kNotFound) << outcomes[1];
  EXPECT_THAT(outcomes[2], IsOk());
  EXPECT_TRUE(chained);
  EXPECT_EQ(StoredBatches(store, "s"), 3u);
}

}  // namespace
}  // namespace starref
