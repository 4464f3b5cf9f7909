// postgres_store.h — the SessionStore on PostgreSQL (libpq), shared by several servers. Sessions,
// batches and leases are tables of one database; a lease names the server that writes a session
// and an epoch that grows with every takeover. Every write carries its server's epoch and is
// refused, in its own transaction, once another server has taken the session (fencing); a write
// also renews the lease, which otherwise ends after `lease_s`.
#ifndef STARREF_SERVER_POSTGRES_STORE_H_
#define STARREF_SERVER_POSTGRES_STORE_H_

#include <memory>
#include <mutex>
#include <string>

#include "server/session_store.h"

struct pg_conn;

namespace starref {

struct PostgresStoreOptions {
  std::string uri;         // postgres://USER[:PASSWORD]@HOST[:PORT]/DB[?…] or a libpq key=value string
  std::string replica_id;  // this server's name in the leases (unique among the servers)
  double lease_s = 5;      // a lease not renewed by a write for this long may be taken over
};

class PostgresSessionStore final : public SessionStore {
 public:
  // Connects (twice: writes, and reads with leases) and creates the tables if missing.
  // UNAVAILABLE naming the server when it cannot be reached.
  static absl::StatusOr<std::unique_ptr<PostgresSessionStore>> Open(PostgresStoreOptions options);
  ~PostgresSessionStore() override;

  absl::Status Commit(absl::Span<const StoreWrite> writes) override;
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override;
  absl::StatusOr<std::optional<StoredSession>> LoadSession(const std::string& session_id) override;
  // A query of the sessions table by a key no session id can be (ids start with a letter).
  absl::Status CheckReachable() override { return LoadSession("-readyz-probe-").status(); }
  absl::Status ReadBatches(const std::string& session_id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override;
  bool shared() const override { return true; }
  absl::StatusOr<uint64_t> TakeLease(const std::string& session_id, uint64_t held = 0) override;
  void ReleaseLeases() override;
  absl::StatusOr<std::map<std::string, uint64_t>> LeaseEpochs() override;
  double lease_seconds() const override { return options_.lease_s; }
  std::string Describe() const override;

 private:
  class Connection;
  explicit PostgresSessionStore(PostgresStoreOptions options);
  absl::Status Apply(Connection& c, const StoreWrite& w);
  absl::Status CheckLease(Connection& c, const std::string& session_id, uint64_t epoch);
  absl::StatusOr<std::vector<StoredSession>> Sessions(const char* where, const std::string& id);

  PostgresStoreOptions options_;
  std::string where_;  // host and database, for messages (never the password)
  // Commits; reads and leases; replays (a long one must not hold up the reads).
  std::mutex write_mu_, read_mu_, replay_mu_;
  std::unique_ptr<Connection> writer_, reader_, replayer_;
};

}  // namespace starref

#endif  // STARREF_SERVER_POSTGRES_STORE_H_
