// memory_store.h — a SessionStore in the process's memory: nothing survives the process. For
// tests, benchmarks and a server run without --data-dir.
#ifndef STARREF_SERVER_MEMORY_STORE_H_
#define STARREF_SERVER_MEMORY_STORE_H_

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <tuple>

#include "server/session_store.h"

namespace starref {

class MemorySessionStore final : public SessionStore {
 public:
  absl::Status Commit(absl::Span<const StoreWrite> writes) override;
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override;
  absl::Status ReadBatches(const std::string& session_id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override;
  std::string Describe() const override { return "memory (sessions end with the process)"; }

 private:
  struct Entry {
    StoredSession session;
    std::vector<std::shared_ptr<const StoredBatch>> batches;  // shared: reads copy pointers, not payloads
    std::map<std::pair<std::string, uint64_t>, size_t> keys;  // (stream, sequence) → index in batches
  };
  std::mutex mu_;
  std::map<std::string, Entry> sessions_;
};

}  // namespace starref

#endif  // STARREF_SERVER_MEMORY_STORE_H_
