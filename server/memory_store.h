// memory_store.h — a SessionStore in the process's memory: nothing survives the process. For
// tests, benchmarks and a server run without --data-dir.
#ifndef STARREF_SERVER_MEMORY_STORE_H_
#define STARREF_SERVER_MEMORY_STORE_H_

#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <tuple>
#include <vector>

#include "absl/strings/string_view.h"

#include "server/session_store.h"

namespace starref {

class MemorySessionStore final : public SessionStore {
 public:
  MemorySessionStore();
  ~MemorySessionStore() override;

  absl::Status Commit(absl::Span<const StoreWrite> writes) override;
  bool commit_may_block() const override { return false; }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override;
  absl::Status ReadBatches(const std::string& session_id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override;
  std::string Describe() const override { return "memory (sessions end with the process)"; }

 private:
  // Payloads are copied into blocks that double in size from 64 KiB to 1 MiB and are 2 MiB (a
  // huge page) from then on. Fresh memory costs a page fault per 4 KiB on first touch (several
  // microseconds each on a virtual machine; a batch of 100 samples is about 6 KiB), and the kernel
  // zeroes it at about 1 GB/s there. 2 MiB blocks are therefore made and populated ahead of need
  // by a thread of their own (kReadyBlocks of them, once a session has needed one). A block a
  // commit maps itself (the small ones, or a 2 MiB one when none is ready) is not populated: its
  // pages fault in as batches arrive. Commits run one at a time, and hundreds of sessions started
  // together cross their block sizes together: populating there would hold every session's
  // commit for the sum of their zeroing (500 × 128 KiB ≈ 64 ms).
  struct Block {
    Block(size_t bytes, bool populate);
    ~Block();
    char* data = nullptr;
    size_t size = 0, used = 0;
  };
  // A ready 2 MiB block, or null when none is (the provisioning thread is then woken).
  std::shared_ptr<Block> TakeReadyBlock();
  void ProvisionLoop();
  struct HeldBatch {
    std::string stream_id;
    uint64_t sequence = 0;
    absl::string_view payload;  // in one of its session's blocks
  };
  struct Entry {
    StoredSession session;
    std::vector<HeldBatch> batches;
    std::vector<std::shared_ptr<Block>> blocks;               // shared with reads in progress
    std::map<std::pair<std::string, uint64_t>, size_t> keys;  // (stream, sequence) → index in batches
  };
  // A copy of `bytes` in the entry's blocks; ResourceExhausted if no memory can be mapped.
  absl::StatusOr<absl::string_view> Keep(Entry& e, absl::string_view bytes);

  std::mutex mu_;
  std::map<std::string, Entry> sessions_;

  std::mutex ready_mu_;
  std::condition_variable wake_provisioner_;
  std::vector<std::shared_ptr<Block>> ready_;
  bool stopping_ = false;
  bool wanted_ = false;            // a session has needed a 2 MiB block: from then on some are kept ready
  bool provision_failed_ = false;  // the last mapping failed: not tried again until a block is taken
  std::thread provisioner_;
};

}  // namespace starref

#endif  // STARREF_SERVER_MEMORY_STORE_H_
