// session_store.h — where the server keeps its sessions (design §8: an acknowledged sample is
// never lost). An engine holds, per session, its configuration, its sample batches keyed by
// (stream, sequence) in the order they were committed, the latest running-estimate snapshot and,
// once finalised, the summary. Everything is opaque bytes (serialised protobuf messages chosen by
// the caller), so an engine knows nothing of gRPC or of the messages' meaning.
#ifndef STARREF_SERVER_SESSION_STORE_H_
#define STARREF_SERVER_SESSION_STORE_H_

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/status_macros.h"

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
    kReleaseLease,   // shared stores: this server's lease (lease_epoch) ends now; elsewhere nothing
  };
  Kind kind = Kind::kNone;
  std::string session_id;
  std::string stream_id;
  uint64_t sequence = 0;
  std::string bytes;
  // Shared stores: the epoch of this server's lease on the session, checked (and the lease
  // renewed) in the write's transaction; a write under a lease since taken over fails (fencing).
  uint64_t lease_epoch = 0;
};

struct StoredSession {
  std::string session_id;
  std::string config;
  std::optional<std::string> snapshot;
  std::optional<std::string> summary;
  uint64_t lease_epoch = 0;  // shared stores: the current epoch of its lease
};

// The payload a shared store puts on the error of a write whose lease was taken over: the server
// no longer writes that session until it takes the lease again.
inline constexpr char kLeaseLostPayload[] = "type.starref/lease-lost";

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

  // One session; nullopt if there is none.
  virtual absl::StatusOr<std::optional<StoredSession>> LoadSession(const std::string& session_id) {
    ASSIGN_OR_RETURN(std::vector<StoredSession> all, LoadSessions());
    for (StoredSession& s : all) {
      if (s.session_id == session_id) return std::move(s);
    }
    return std::nullopt;
  }

  // Several servers on one store (PostgreSQL): sessions are then loaded when asked for, and each
  // is written by one server at a time, the holder of its lease. Embedded stores have one server.
  virtual bool shared() const { return false; }
  // Whether the store answers now (GET /readyz). An embedded store lives in the process: OK.
  virtual absl::Status CheckReachable() { return absl::OkStatus(); }
  // The store's size on this machine's disk, bytes (0: none here, as for memory or PostgreSQL).
  virtual uint64_t SizeBytes() const { return 0; }
  // Shared stores: takes the lease on `session_id` for this server, as a new epoch, unless another
  // server's is still current (UNAVAILABLE naming it and when its lease ends, with "retry in S s");
  // NOT_FOUND for an unknown session. If `held` is this server's current epoch, renews it and
  // returns it unchanged. The lease lasts while writes under it renew it.
  virtual absl::StatusOr<uint64_t> TakeLease(const std::string& session_id, uint64_t held = 0) {
    (void)session_id;
    return held;
  }
  // Shared stores: the current epoch of every session's lease, by session id.
  virtual absl::StatusOr<std::map<std::string, uint64_t>> LeaseEpochs() { return std::map<std::string, uint64_t>{}; }
  // Shared stores: how long a lease lasts without a write renewing it, s.
  virtual double lease_seconds() const { return 0; }
  // Shared stores: ends this server's leases at once (a graceful stop), so others take over now.
  virtual void ReleaseLeases() {}

  // Whether Commit may wait on a disk or a network. A store whose commits never do (memory) lets
  // the commit queue commit on the thread that submitted, without a hand-off to its writer.
  virtual bool commit_may_block() const { return true; }

  // A short description for logs ("sqlite /data/starref.db (synchronous=FULL)", "memory").
  virtual std::string Describe() const = 0;
};

}  // namespace starref

#endif  // STARREF_SERVER_SESSION_STORE_H_
