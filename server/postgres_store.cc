#include "server/postgres_store.h"

#include <libpq-fe.h>

#include <cmath>
#include <cstring>
#include <map>
#include <set>

#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/retry_hint.h"

namespace starref {
namespace {

constexpr int kSchemaVersion = 1;

// Created once, under an advisory lock so that replicas starting together do not race.
constexpr char kSchema[] = R"sql(
CREATE TABLE IF NOT EXISTS starref_schema (version integer NOT NULL);
CREATE TABLE IF NOT EXISTS starref_sessions (
  session_id text PRIMARY KEY,
  config bytea NOT NULL,
  snapshot bytea,
  summary bytea);
CREATE TABLE IF NOT EXISTS starref_batches (
  position bigserial PRIMARY KEY,  -- commit order (one writer per session at a time)
  session_id text NOT NULL REFERENCES starref_sessions ON DELETE CASCADE,
  stream_id text NOT NULL,
  sequence bigint NOT NULL,
  payload bytea NOT NULL,
  UNIQUE (session_id, stream_id, sequence));
CREATE INDEX IF NOT EXISTS starref_batches_by_session ON starref_batches (session_id, position);
CREATE TABLE IF NOT EXISTS starref_leases (
  session_id text PRIMARY KEY REFERENCES starref_sessions ON DELETE CASCADE,
  holder text NOT NULL,
  epoch bigint NOT NULL,
  expires_at timestamptz NOT NULL);
)sql";

// A parameter of a statement: text, or bytes (bytea, sent in binary).
struct Param {
  std::string value;
  bool binary = false;
};

// Parameters as libpq takes them (pointers into `params`, which must outlive this).
struct Marshalled {
  explicit Marshalled(const std::vector<Param>& params) {
    for (const Param& p : params) {
      values.push_back(p.value.data());
      lengths.push_back(static_cast<int>(p.value.size()));
      formats.push_back(p.binary ? 1 : 0);
    }
  }
  int count() const { return static_cast<int>(values.size()); }
  std::vector<const char*> values;
  std::vector<int> lengths, formats;
};

uint64_t BigEndian64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

}  // namespace

// One libpq connection, reconnected when it breaks. Results come back in binary (bytea as bytes,
// bigint as 8 bytes big-endian).
class PostgresSessionStore::Connection {
 public:
  using Result = std::unique_ptr<PGresult, decltype(&PQclear)>;

  Connection(std::string conninfo, std::string where, std::string settings)
      : conninfo_(std::move(conninfo)), where_(std::move(where)), settings_(std::move(settings)) {}
  ~Connection() {
    if (conn_ != nullptr) PQfinish(conn_);
  }

  absl::Status Connect() {
    if (conn_ != nullptr && PQstatus(conn_) == CONNECTION_OK) return absl::OkStatus();
    if (conn_ != nullptr) PQfinish(conn_);
    conn_ = PQconnectdb(conninfo_.c_str());
    if (PQstatus(conn_) != CONNECTION_OK) {
      const std::string why = PQerrorMessage(conn_);
      PQfinish(conn_);
      conn_ = nullptr;
      return absl::UnavailableError(absl::StrFormat("postgres %s: cannot connect: %s", where_, Trim(why)));
    }
    Result r(PQexec(conn_, settings_.c_str()), &PQclear);
    if (PQresultStatus(r.get()) != PGRES_COMMAND_OK) return Failure(r.get());
    return absl::OkStatus();
  }

  // Runs `sql` with `params`; `rows` true for a statement that returns rows.
  absl::StatusOr<Result> Exec(const char* sql, const std::vector<Param>& params, bool rows = false) {
    RETURN_IF_ERROR(Connect());
    const Marshalled m(params);
    Result r(PQexecParams(conn_, sql, m.count(), nullptr, m.values.data(), m.lengths.data(), m.formats.data(), 1),
             &PQclear);
    const ExecStatusType status = PQresultStatus(r.get());
    if (status != (rows ? PGRES_TUPLES_OK : PGRES_COMMAND_OK)) return Failure(r.get());
    return r;
  }

  // Runs `sql` and hands each row to `visit` as it arrives (single-row mode: a session's batches
  // are not all held in memory at once).
  absl::Status Stream(const char* sql, const std::vector<Param>& params,
                      const std::function<absl::Status(PGresult*)>& visit) {
    RETURN_IF_ERROR(Connect());
    const Marshalled m(params);
    if (PQsendQueryParams(conn_, sql, m.count(), nullptr, m.values.data(), m.lengths.data(), m.formats.data(), 1) ==
            0 ||
        PQsetSingleRowMode(conn_) == 0) {
      return absl::UnavailableError(absl::StrFormat("postgres %s: %s", where_, Trim(PQerrorMessage(conn_))));
    }
    absl::Status outcome;
    while (PGresult* raw = PQgetResult(conn_)) {
      Result r(raw, &PQclear);
      const ExecStatusType status = PQresultStatus(raw);
      if (status == PGRES_SINGLE_TUPLE) {
        if (outcome.ok()) outcome = visit(raw);  // after an error the rest is drained, unread
      } else if (status != PGRES_TUPLES_OK && outcome.ok()) {
        outcome = Failure(raw);
      }
    }
    return outcome;
  }

  // Statements without parameters (several may be given at once).
  absl::Status Run(const char* sql) {
    RETURN_IF_ERROR(Connect());
    Result r(PQexec(conn_, sql), &PQclear);
    if (PQresultStatus(r.get()) != PGRES_COMMAND_OK && PQresultStatus(r.get()) != PGRES_TUPLES_OK) {
      return Failure(r.get());
    }
    return absl::OkStatus();
  }

  // An error of a statement, named by its SQLSTATE class: UNAVAILABLE when the server or the
  // link is at fault (it may work again), INTERNAL otherwise.
  absl::Status Failure(const PGresult* r) {
    const char* state = r == nullptr ? nullptr : PQresultErrorField(r, PG_DIAG_SQLSTATE);
    const std::string sqlstate = state == nullptr ? "" : state;
    std::string message = r == nullptr ? PQerrorMessage(conn_) : PQresultErrorMessage(r);
    if (message.empty()) message = PQerrorMessage(conn_);
    const std::string text = absl::StrFormat("postgres %s: %s%s", where_, Trim(message),
                                             sqlstate.empty() ? "" : " (SQLSTATE " + sqlstate + ")");
    last_sqlstate_ = sqlstate;
    if (PQstatus(conn_) != CONNECTION_OK || sqlstate.empty() || sqlstate.rfind("08", 0) == 0 ||
        sqlstate.rfind("53", 0) == 0 || sqlstate.rfind("57", 0) == 0 || sqlstate == "55P03" || sqlstate == "40001" ||
        sqlstate == "40P01") {
      return absl::UnavailableError(text);
    }
    return absl::InternalError(text);
  }

  const std::string& last_sqlstate() const { return last_sqlstate_; }

 private:
  static std::string Trim(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
  }

  std::string conninfo_, where_, settings_;
  std::string last_sqlstate_;
  pg_conn* conn_ = nullptr;
};

PostgresSessionStore::PostgresSessionStore(PostgresStoreOptions options) : options_(std::move(options)) {}
PostgresSessionStore::~PostgresSessionStore() = default;

absl::StatusOr<std::unique_ptr<PostgresSessionStore>> PostgresSessionStore::Open(PostgresStoreOptions options) {
  if (options.replica_id.empty()) return absl::InvalidArgumentError("a shared store needs a replica id (--replica-id)");
  if (!(options.lease_s > 0) || !std::isfinite(options.lease_s)) {
    return absl::InvalidArgumentError(absl::StrFormat("--lease-s = %g; must be positive", options.lease_s));
  }
  auto store = std::unique_ptr<PostgresSessionStore>(new PostgresSessionStore(options));
  // Where, for messages: libpq's own parse of the URI, without the password.
  char* error = nullptr;
  PQconninfoOption* parsed = PQconninfoParse(options.uri.c_str(), &error);
  if (parsed == nullptr) {
    const std::string why = error != nullptr ? error : "cannot parse";
    PQfreemem(error);
    return absl::InvalidArgumentError(absl::StrFormat("--store %s: %s", "postgres URI", why));
  }
  std::map<std::string, std::string> fields;
  for (PQconninfoOption* o = parsed; o->keyword != nullptr; ++o) {
    if (o->val != nullptr) fields[o->keyword] = o->val;
  }
  PQconninfoFree(parsed);
  store->where_ = absl::StrFormat(
      "%s:%s/%s", fields.count("host") ? fields["host"] : "localhost", fields.count("port") ? fields["port"] : "5432",
      fields.count("dbname") ? fields["dbname"] : (fields.count("user") ? fields["user"] : ""));
  // A server stopped (SIGSTOP, a stalled VM) inside a transaction would hold the lease row's lock;
  // PostgreSQL ends such a session after one lease, and a lease waits no longer than that for a lock.
  const int lease_ms = static_cast<int>(std::ceil(options.lease_s * 1000));
  const std::string settings = absl::StrFormat(
      "SET idle_in_transaction_session_timeout = %d; SET lock_timeout = %d; SET client_min_messages = warning; "
      "SET application_name = 'starref %s'",
      lease_ms, lease_ms, options.replica_id);
  store->writer_ = std::make_unique<Connection>(options.uri, store->where_, settings);
  store->reader_ = std::make_unique<Connection>(options.uri, store->where_, settings);
  store->replayer_ = std::make_unique<Connection>(options.uri, store->where_, settings);
  RETURN_IF_ERROR(store->writer_->Connect());
  RETURN_IF_ERROR(store->reader_->Connect());
  Connection& c = *store->writer_;
  RETURN_IF_ERROR(c.Run("BEGIN"));
  absl::Status schema = c.Run("SELECT pg_advisory_xact_lock(7335100101)");  // "starref" schema lock
  if (schema.ok()) schema = c.Run(kSchema);
  absl::StatusOr<Connection::Result> version;
  if (schema.ok()) {
    version = c.Exec("SELECT version::bigint FROM starref_schema", {}, true);
    schema = version.status();
  }
  if (schema.ok() && PQntuples(version->get()) == 0) {
    schema = c.Exec("INSERT INTO starref_schema VALUES ($1)", {{std::to_string(kSchemaVersion)}}).status();
  } else if (schema.ok()) {
    const uint64_t found = BigEndian64(PQgetvalue(version->get(), 0, 0));
    if (found != kSchemaVersion) {
      schema = absl::FailedPreconditionError(absl::StrFormat("postgres %s: schema version %d, this server knows %d",
                                                             store->where_, found, kSchemaVersion));
    }
  }
  if (!schema.ok()) {
    (void)c.Run("ROLLBACK");
    return schema;
  }
  RETURN_IF_ERROR(c.Run("COMMIT"));
  return store;
}

absl::Status PostgresSessionStore::CheckLease(Connection& c, const std::string& session_id, uint64_t epoch) {
  // Also the renewal: the lease runs for another lease_s from this write.
  ASSIGN_OR_RETURN(
      Connection::Result r,
      c.Exec(
          "UPDATE starref_leases SET expires_at = now() + make_interval(secs => $4) "
          "WHERE session_id = $1 AND holder = $2 AND epoch = $3",
          {{session_id}, {options_.replica_id}, {std::to_string(epoch)}, {absl::StrFormat("%.3f", options_.lease_s)}}));
  if (std::strcmp(PQcmdTuples(r.get()), "1") == 0) return absl::OkStatus();
  ASSIGN_OR_RETURN(Connection::Result now,
                   c.Exec("SELECT holder, epoch FROM starref_leases WHERE session_id = $1", {{session_id}}, true));
  if (PQntuples(now.get()) == 0) return absl::NotFoundError(absl::StrFormat("session %s does not exist", session_id));
  absl::Status lost = absl::UnavailableError(absl::StrFormat(
      "session %s: this server (%s) no longer holds its lease (epoch %d): server %s took the session over "
      "(epoch %d); reconnect to resume through it",
      session_id, options_.replica_id, epoch, std::string(PQgetvalue(now.get(), 0, 0), PQgetlength(now.get(), 0, 0)),
      BigEndian64(PQgetvalue(now.get(), 0, 1))));
  lost.SetPayload(kLeaseLostPayload, absl::Cord(session_id));
  return lost;
}

absl::Status PostgresSessionStore::Apply(Connection& c, const StoreWrite& w) {
  const std::string& id = w.session_id;
  switch (w.kind) {
    case StoreWrite::Kind::kNone: return absl::OkStatus();
    case StoreWrite::Kind::kCreateSession: {
      absl::StatusOr<Connection::Result> r =
          c.Exec("INSERT INTO starref_sessions (session_id, config) VALUES ($1, $2)", {{id}, {w.bytes, true}});
      if (!r.ok() && c.last_sqlstate() == "23505") {
        return absl::AlreadyExistsError(absl::StrFormat("session %s exists already", id));
      }
      RETURN_IF_ERROR(r.status());
      // Epoch 1 is the creator's, already ended: its first write renews it, and until then any
      // server that is asked to write the session takes it at once (the balancer chooses).
      return c.Exec("INSERT INTO starref_leases VALUES ($1, $2, 1, now())", {{id}, {options_.replica_id}}).status();
    }
    case StoreWrite::Kind::kAppendBatch: {
      const std::string seq = std::to_string(w.sequence);
      absl::StatusOr<Connection::Result> r = c.Exec(
          "INSERT INTO starref_batches (session_id, stream_id, sequence, payload) VALUES ($1, $2, $3, $4) "
          "ON CONFLICT (session_id, stream_id, sequence) DO NOTHING",
          {{id}, {w.stream_id}, {seq}, {w.bytes, true}});
      if (!r.ok() && c.last_sqlstate() == "23503") {
        return absl::NotFoundError(absl::StrFormat("session %s does not exist", id));
      }
      RETURN_IF_ERROR(r.status());
      if (std::strcmp(PQcmdTuples(r->get()), "1") == 0) return absl::OkStatus();
      ASSIGN_OR_RETURN(Connection::Result held,
                       c.Exec("SELECT payload = $4 FROM starref_batches WHERE session_id = $1 AND stream_id = $2 "
                              "AND sequence = $3",
                              {{id}, {w.stream_id}, {seq}, {w.bytes, true}}, true));
      if (PQntuples(held.get()) == 1 && PQgetvalue(held.get(), 0, 0)[0] == 1) return absl::OkStatus();
      return absl::AlreadyExistsError(absl::StrFormat("session %s, stream \"%s\": another batch %d is stored already",
                                                      id, w.stream_id, w.sequence));
    }
    case StoreWrite::Kind::kSaveSnapshot:
    case StoreWrite::Kind::kSaveSummary: {
      const char* sql = w.kind == StoreWrite::Kind::kSaveSnapshot
                            ? "UPDATE starref_sessions SET snapshot = $2 WHERE session_id = $1"
                            : "UPDATE starref_sessions SET summary = $2 WHERE session_id = $1";
      ASSIGN_OR_RETURN(Connection::Result r, c.Exec(sql, {{id}, {w.bytes, true}}));
      if (std::strcmp(PQcmdTuples(r.get()), "1") != 0) {
        return absl::NotFoundError(absl::StrFormat("session %s does not exist", id));
      }
      return absl::OkStatus();
    }
    case StoreWrite::Kind::kDeleteSession:
      return c.Exec("DELETE FROM starref_sessions WHERE session_id = $1", {{id}}).status();
    case StoreWrite::Kind::kReleaseLease:  // if it is still ours
      return c
          .Exec("UPDATE starref_leases SET expires_at = now() WHERE session_id = $1 AND holder = $2 AND epoch = $3",
                {{id}, {options_.replica_id}, {std::to_string(w.lease_epoch)}})
          .status();
  }
  return absl::InternalError("unknown store write");
}

absl::Status PostgresSessionStore::Commit(absl::Span<const StoreWrite> writes) {
  std::lock_guard<std::mutex> lock(write_mu_);
  Connection& c = *writer_;
  RETURN_IF_ERROR(c.Run("BEGIN"));
  absl::Status s;
  // Sessions created in this transaction are the creator's (epoch 1): nothing to check yet.
  std::set<std::string> created;
  for (const StoreWrite& w : writes) {
    if (w.kind == StoreWrite::Kind::kCreateSession) created.insert(w.session_id);
  }
  std::set<std::pair<std::string, uint64_t>> checked;
  for (const StoreWrite& w : writes) {
    if (w.kind == StoreWrite::Kind::kNone || w.kind == StoreWrite::Kind::kReleaseLease ||
        created.count(w.session_id) > 0) {
      continue;
    }
    if (w.lease_epoch == 0) {
      s = absl::FailedPreconditionError(
          absl::StrFormat("session %s: a write to a shared store without a lease", w.session_id));
      break;
    }
    if (checked.insert({w.session_id, w.lease_epoch}).second) {
      s = CheckLease(c, w.session_id, w.lease_epoch);
      if (!s.ok()) break;
    }
  }
  for (size_t i = 0; s.ok() && i < writes.size(); ++i) s = Apply(c, writes[i]);
  if (s.ok()) s = c.Run("COMMIT");
  if (!s.ok()) (void)c.Run("ROLLBACK");
  return s;
}

absl::StatusOr<std::vector<StoredSession>> PostgresSessionStore::Sessions(const char* where, const std::string& id) {
  const std::string sql = absl::StrCat(
      "SELECT s.session_id, s.config, s.snapshot, s.summary, COALESCE(l.epoch, 0) FROM starref_sessions s "
      "LEFT JOIN starref_leases l USING (session_id) ",
      where, " ORDER BY s.session_id");
  std::lock_guard<std::mutex> lock(read_mu_);
  std::vector<Param> params;
  if (!id.empty()) params.push_back({id});
  ASSIGN_OR_RETURN(Connection::Result r, reader_->Exec(sql.c_str(), params, true));
  std::vector<StoredSession> out;
  const auto field = [&](int row, int col) {
    return std::string(PQgetvalue(r.get(), row, col), PQgetlength(r.get(), row, col));
  };
  for (int row = 0; row < PQntuples(r.get()); ++row) {
    StoredSession s{.session_id = field(row, 0), .config = field(row, 1)};
    if (!PQgetisnull(r.get(), row, 2)) s.snapshot = field(row, 2);
    if (!PQgetisnull(r.get(), row, 3)) s.summary = field(row, 3);
    s.lease_epoch = BigEndian64(PQgetvalue(r.get(), row, 4));
    out.push_back(std::move(s));
  }
  return out;
}

absl::StatusOr<std::vector<StoredSession>> PostgresSessionStore::LoadSessions() { return Sessions("", ""); }

absl::StatusOr<std::optional<StoredSession>> PostgresSessionStore::LoadSession(const std::string& session_id) {
  ASSIGN_OR_RETURN(std::vector<StoredSession> found, Sessions("WHERE s.session_id = $1", session_id));
  if (found.empty()) return std::nullopt;
  return std::move(found.front());
}

absl::Status PostgresSessionStore::ReadBatches(const std::string& session_id,
                                               const std::function<absl::Status(const StoredBatch&)>& visit) {
  std::lock_guard<std::mutex> lock(replay_mu_);
  return replayer_->Stream(
      "SELECT stream_id, sequence, payload FROM starref_batches WHERE session_id = $1 ORDER BY position",
      {{session_id}}, [&](PGresult* r) {
        StoredBatch b{.stream_id = std::string(PQgetvalue(r, 0, 0), PQgetlength(r, 0, 0)),
                      .sequence = BigEndian64(PQgetvalue(r, 0, 1)),
                      .payload = std::string(PQgetvalue(r, 0, 2), PQgetlength(r, 0, 2))};
        return visit(b);
      });
}

absl::StatusOr<uint64_t> PostgresSessionStore::TakeLease(const std::string& session_id, uint64_t held) {
  std::lock_guard<std::mutex> lock(read_mu_);
  Connection& c = *reader_;
  const std::string lease = absl::StrFormat("%.3f", options_.lease_s);
  if (held > 0) {
    ASSIGN_OR_RETURN(Connection::Result renewed,
                     c.Exec("UPDATE starref_leases SET expires_at = now() + make_interval(secs => $4) "
                            "WHERE session_id = $1 AND holder = $2 AND epoch = $3 RETURNING epoch",
                            {{session_id}, {options_.replica_id}, {std::to_string(held)}, {lease}}, true));
    if (PQntuples(renewed.get()) == 1) return held;
  }
  // A new epoch when the lease is free, ended, or already this server's (a server that lost
  // track of its lease takes it again, fencing what it wrote before).
  ASSIGN_OR_RETURN(Connection::Result r,
                   c.Exec("INSERT INTO starref_leases (session_id, holder, epoch, expires_at) "
                          "SELECT $1, $2, 1, now() + make_interval(secs => $3) "
                          "FROM starref_sessions WHERE session_id = $1 "
                          "ON CONFLICT (session_id) DO UPDATE SET holder = EXCLUDED.holder, "
                          "epoch = starref_leases.epoch + 1, expires_at = EXCLUDED.expires_at "
                          "WHERE starref_leases.expires_at <= now() OR starref_leases.holder = EXCLUDED.holder "
                          "RETURNING epoch",
                          {{session_id}, {options_.replica_id}, {lease}}, true));
  if (PQntuples(r.get()) == 1) return BigEndian64(PQgetvalue(r.get(), 0, 0));
  ASSIGN_OR_RETURN(Connection::Result holder,
                   c.Exec("SELECT holder, epoch, GREATEST(EXTRACT(EPOCH FROM expires_at - now()), 0)::float8 "
                          "FROM starref_leases WHERE session_id = $1",
                          {{session_id}}, true));
  if (PQntuples(holder.get()) == 0) {
    return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", session_id));
  }
  double wait = 0;
  const uint64_t bits = BigEndian64(PQgetvalue(holder.get(), 0, 2));
  std::memcpy(&wait, &bits, sizeof wait);
  return absl::UnavailableError(
      absl::StrFormat("session %s is written by server %s (lease epoch %d) for up to %.3f s more%s", session_id,
                      std::string(PQgetvalue(holder.get(), 0, 0), PQgetlength(holder.get(), 0, 0)),
                      BigEndian64(PQgetvalue(holder.get(), 0, 1)), wait, RetryInSuffix(std::max(wait, 0.05))));
}

absl::StatusOr<std::map<std::string, uint64_t>> PostgresSessionStore::LeaseEpochs() {
  std::lock_guard<std::mutex> lock(read_mu_);
  ASSIGN_OR_RETURN(Connection::Result r, reader_->Exec("SELECT session_id, epoch FROM starref_leases", {}, true));
  std::map<std::string, uint64_t> out;
  for (int row = 0; row < PQntuples(r.get()); ++row) {
    out[std::string(PQgetvalue(r.get(), row, 0), PQgetlength(r.get(), row, 0))] =
        BigEndian64(PQgetvalue(r.get(), row, 1));
  }
  return out;
}

void PostgresSessionStore::ReleaseLeases() {
  std::lock_guard<std::mutex> lock(read_mu_);
  (void)reader_->Exec("UPDATE starref_leases SET expires_at = now() WHERE holder = $1", {{options_.replica_id}});
}

std::string PostgresSessionStore::Describe() const {
  return absl::StrFormat("postgres %s (replica %s, lease %g s)", where_, options_.replica_id, options_.lease_s);
}

}  // namespace starref
