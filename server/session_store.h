// session_store.h — where the server keeps its sessions (DESIGN §8: an acknowledged sample is
// never lost). An engine holds, per session, its configuration, its sample batches keyed by
// (stream, sequence) in the order they were committed, the latest running-estimate snapshot and,
// once finalised, the summary. Everything is opaque bytes (serialised protobuf messages chosen by
// the caller), so an engine knows nothing of gRPC or of the messages' meaning.
#ifndef STARREF_SERVER_SESSION_STORE_H_
#define STARREF_SERVER_SESSION_STORE_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"

namespace starref {

struct StoreWrite {
  enum class Kind {
    kNone,           // nothing to write (keeps a reply in commit order)
    kCreateSession,  // bytes: the configuration; fails if the id exists
    kAppendBatch,    // bytes: the batch; the same batch again is a no-op; fails if another batch holds
                     // (session, stream, sequence) or the session does not exist
    kSaveSnapshot,   // bytes: the latest running estimate
    kSaveSummary,    // bytes: the summary; marks the session finalised
    kDeleteSession,  // the session and everything it holds
  };
  Kind kind = Kind::kNone;
  std::string session_id;
  std::string stream_id;
  uint64_t sequence = 0;
  std::string bytes;
};

struct StoredSession {
  std::string session_id;
  std::string config;
  std::optional<std::string> snapshot;
  std::optional<std::string> summary;
};

struct StoredBatch {
  std::string stream_id;
  uint64_t sequence = 0;
  std::string payload;
};

class SessionStore {
 public:
  virtual ~SessionStore() = default;

  // Applies every write in one transaction, all or none; durable when it returns OK (as far as
  // the engine's durability setting promises). UNAVAILABLE for a full disk, a read-only or locked
  // store, an I/O error; INTERNAL for corruption; both name the cause and the file.
  virtual absl::Status Commit(absl::Span<const StoreWrite> writes) = 0;

  // Every session, in id order.
  virtual absl::StatusOr<std::vector<StoredSession>> LoadSessions() = 0;

  // The batches of a session in the order they were committed (none for an unknown session).
  // Stops at the first error `visit` returns and returns it.
  virtual absl::Status ReadBatches(const std::string& session_id,
                                   const std::function<absl::Status(const StoredBatch&)>& visit) = 0;

  // A short description for logs ("sqlite /data/starref.db (synchronous=FULL)", "memory").
  virtual std::string Describe() const = 0;
};

}  // namespace starref

#endif  // STARREF_SERVER_SESSION_STORE_H_
