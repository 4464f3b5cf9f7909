#include "server/sqlite_store.h"

#include <filesystem>

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <optional>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {
namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS sessions (
  id       TEXT PRIMARY KEY,
  config   BLOB NOT NULL,   -- starref.v1.SessionConfig
  snapshot BLOB,            -- starref.v1.RunningEstimate, the latest written
  summary  BLOB             -- starref.v1.AssessmentSummary once finalised
);
CREATE TABLE IF NOT EXISTS batches (
  session_id TEXT NOT NULL,
  stream_id  TEXT NOT NULL,
  sequence   INTEGER NOT NULL,
  payload    BLOB NOT NULL,  -- starref.v1.SampleBatch
  PRIMARY KEY (session_id, stream_id, sequence)
);
CREATE INDEX IF NOT EXISTS batches_in_order ON batches (session_id);  -- entries sort by (session_id, rowid)
)sql";

// SQLite's result → a status naming the file: what the operator can mend is UNAVAILABLE.
absl::Status StoreError(int rc, sqlite3* db, const std::string& path, absl::string_view what) {
  const std::string detail = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  const std::string message = absl::StrFormat("store %s: %s: %s", path, what, detail);
  switch (rc & 0xff) {
    case SQLITE_FULL:
    case SQLITE_IOERR:
    case SQLITE_READONLY:
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
    case SQLITE_CANTOPEN:
    case SQLITE_PERM: return absl::UnavailableError(message);
    case SQLITE_CONSTRAINT: return absl::AlreadyExistsError(message);
    default: return absl::InternalError(message);
  }
}

absl::Status Exec(sqlite3* db, const std::string& path, const std::string& sql) {
  char* error = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
  if (rc == SQLITE_OK) return absl::OkStatus();
  std::string detail = error != nullptr ? error : sqlite3_errstr(rc);
  sqlite3_free(error);
  absl::Status s = StoreError(rc, nullptr, path, sql.substr(0, sql.find_first_of("(\n")));
  return absl::Status(s.code(), absl::StrFormat("store %s: %s", path, detail));
}

absl::StatusOr<sqlite3*> OpenConnection(const std::string& path, int flags) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    absl::Status s = StoreError(rc, db, path, "cannot open");
    sqlite3_close(db);
    return s;
  }
  sqlite3_extended_result_codes(db, 1);
  sqlite3_busy_timeout(db, 5000);
  return db;
}

void Finalize(sqlite3_stmt*& s) {
  sqlite3_finalize(s);
  s = nullptr;
}

// Resets the statement when it goes out of scope, whatever happened.
class Bound {
 public:
  explicit Bound(sqlite3_stmt* s) : s_(s) {}
  ~Bound() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  Bound& Text(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC);
    return *this;
  }
  Bound& Blob(int i, const std::string& v) {
    sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC);
    return *this;
  }
  Bound& Int(int i, int64_t v) {
    sqlite3_bind_int64(s_, i, v);
    return *this;
  }
  int Step() { return sqlite3_step(s_); }

 private:
  sqlite3_stmt* s_;
};

std::string Column(sqlite3_stmt* s, int i) {
  const void* p = sqlite3_column_blob(s, i);
  if (p == nullptr) return {};
  return std::string(static_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(s, i)));
}

// The first column of a one-row PRAGMA; nullopt when it cannot be read.
std::optional<std::string> PragmaValue(sqlite3* db, const char* sql) {
  sqlite3_stmt* s = nullptr;
  if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) != SQLITE_OK) return std::nullopt;
  std::optional<std::string> value;
  if (sqlite3_step(s) == SQLITE_ROW) {
    const unsigned char* text = sqlite3_column_text(s, 0);
    value = text == nullptr ? "" : reinterpret_cast<const char*>(text);
  }
  sqlite3_finalize(s);
  return value;
}

}  // namespace

absl::StatusOr<std::unique_ptr<SqliteSessionStore>> SqliteSessionStore::Open(const std::string& dir,
                                                                             SqliteStoreOptions options) {
  auto store = std::unique_ptr<SqliteSessionStore>(new SqliteSessionStore());
  store->options_ = options;
  store->path_ = dir + "/starref.db";
  const std::string lock_path = dir + "/starref.lock";
  store->lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (store->lock_fd_ < 0) {
    return absl::UnavailableError(absl::StrFormat("store %s: cannot open: %s", lock_path, std::strerror(errno)));
  }
  if (::flock(store->lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    return absl::UnavailableError(absl::StrFormat(
        "store %s: the data directory is in use by another starref-server (%s is locked)", store->path_, lock_path));
  }
  ASSIGN_OR_RETURN(store->writer_, OpenConnection(store->path_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE));
  sqlite3* w = store->writer_;
  // A file that is not a database fails here, at the first read.
  RETURN_IF_ERROR(Exec(w, store->path_, "PRAGMA journal_mode=WAL"));
  if (PragmaValue(w, "PRAGMA journal_mode") != "wal") {
    return absl::UnavailableError(absl::StrFormat("store %s: cannot switch to WAL mode (read-only?)", store->path_));
  }
  RETURN_IF_ERROR(Exec(w, store->path_,
                       options.sync == StoreSync::kFull ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL"));
  const std::optional<std::string> version_text = PragmaValue(w, "PRAGMA user_version");
  int version = 0;
  if (!version_text || !absl::SimpleAtoi(*version_text, &version)) {
    return absl::InternalError(absl::StrFormat("store %s: cannot read its schema version", store->path_));
  }
  if (version > kSchemaVersion) {
    return absl::FailedPreconditionError(
        absl::StrFormat("store %s: schema version %d was written by a newer starref-server (this one knows %d)",
                        store->path_, version, kSchemaVersion));
  }
  RETURN_IF_ERROR(Exec(w, store->path_, kSchema));
  RETURN_IF_ERROR(Exec(w, store->path_, absl::StrFormat("PRAGMA user_version=%d", kSchemaVersion)));
  if (options.max_bytes > 0) {
    int64_t page = 4096;
    if (const std::optional<std::string> text = PragmaValue(w, "PRAGMA page_size"); text)
      (void)absl::SimpleAtoi(*text, &page);
    RETURN_IF_ERROR(Exec(w, store->path_,
                         absl::StrFormat("PRAGMA max_page_count=%d", std::max<int64_t>(1, options.max_bytes / page))));
  }
  RETURN_IF_ERROR(store->Prepare());
  return store;
}

absl::Status SqliteSessionStore::Prepare() {
  const auto prepare = [&](const char* sql, sqlite3_stmt** out) -> absl::Status {
    const int rc = sqlite3_prepare_v3(writer_, sql, -1, SQLITE_PREPARE_PERSISTENT, out, nullptr);
    if (rc != SQLITE_OK) return StoreError(rc, writer_, path_, sql);
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(prepare("BEGIN IMMEDIATE", &begin_));
  RETURN_IF_ERROR(prepare("COMMIT", &commit_));
  RETURN_IF_ERROR(prepare("ROLLBACK", &rollback_));
  RETURN_IF_ERROR(prepare("INSERT INTO sessions (id, config) VALUES (?1, ?2)", &insert_session_));
  RETURN_IF_ERROR(
      prepare("INSERT INTO batches (session_id, stream_id, sequence, payload) SELECT ?1, ?2, ?3, ?4 "
              "WHERE EXISTS (SELECT 1 FROM sessions WHERE id = ?1) ON CONFLICT DO NOTHING",
              &insert_batch_));
  RETURN_IF_ERROR(prepare("SELECT payload FROM batches WHERE session_id = ?1 AND stream_id = ?2 AND sequence = ?3",
                          &select_batch_));
  RETURN_IF_ERROR(prepare("UPDATE sessions SET snapshot = ?2 WHERE id = ?1", &update_snapshot_));
  RETURN_IF_ERROR(prepare("UPDATE sessions SET summary = ?2 WHERE id = ?1", &update_summary_));
  RETURN_IF_ERROR(prepare("DELETE FROM sessions WHERE id = ?1", &delete_session_));
  RETURN_IF_ERROR(prepare("DELETE FROM batches WHERE session_id = ?1", &delete_batches_));
  return absl::OkStatus();
}

SqliteSessionStore::~SqliteSessionStore() {
  for (sqlite3_stmt** s : {&begin_, &commit_, &rollback_, &insert_session_, &insert_batch_, &select_batch_,
                           &update_snapshot_, &update_summary_, &delete_session_, &delete_batches_}) {
    Finalize(*s);
  }
  sqlite3_close(writer_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

std::string SqliteSessionStore::Describe() const {
  return absl::StrFormat("sqlite %s (synchronous=%s%s)", path_, options_.sync == StoreSync::kFull ? "FULL" : "NORMAL",
                         options_.max_bytes > 0 ? absl::StrFormat(", at most %d bytes", options_.max_bytes) : "");
}

absl::Status SqliteSessionStore::Apply(const StoreWrite& w) {
  const auto done = [&](int rc, sqlite3_stmt* s, absl::string_view what) -> absl::Status {
    if (rc != SQLITE_DONE) return StoreError(rc, writer_, path_, what);
    if (s != nullptr && sqlite3_changes(writer_) == 0) {
      return absl::NotFoundError(absl::StrFormat("store %s: %s: session %s is not stored", path_, what, w.session_id));
    }
    return absl::OkStatus();
  };
  switch (w.kind) {
    case StoreWrite::Kind::kNone:
    case StoreWrite::Kind::kReleaseLease: return absl::OkStatus();
    case StoreWrite::Kind::kCreateSession: {
      Bound b(insert_session_);
      return done(b.Text(1, w.session_id).Blob(2, w.bytes).Step(), nullptr, "creating a session");
    }
    case StoreWrite::Kind::kAppendBatch: {
      {
        Bound b(insert_batch_);
        const int rc = b.Text(1, w.session_id)
                           .Text(2, w.stream_id)
                           .Int(3, static_cast<int64_t>(w.sequence))
                           .Blob(4, w.bytes)
                           .Step();
        if (rc != SQLITE_DONE) return StoreError(rc, writer_, path_, "appending a batch");
        if (sqlite3_changes(writer_) == 1) return absl::OkStatus();
      }
      // Nothing inserted: the session is missing, or the key is taken. The same batch again is
      // already stored (a commit whose success was not reported); another one is a conflict.
      Bound b(select_batch_);
      const int rc = b.Text(1, w.session_id).Text(2, w.stream_id).Int(3, static_cast<int64_t>(w.sequence)).Step();
      if (rc == SQLITE_ROW) {
        if (Column(select_batch_, 0) == w.bytes) return absl::OkStatus();
        return absl::AlreadyExistsError(absl::StrFormat("store %s: session %s holds another batch %d of stream \"%s\"",
                                                        path_, w.session_id, w.sequence, w.stream_id));
      }
      if (rc != SQLITE_DONE) return StoreError(rc, writer_, path_, "appending a batch");
      return absl::NotFoundError(
          absl::StrFormat("store %s: appending a batch: session %s is not stored", path_, w.session_id));
    }
    case StoreWrite::Kind::kSaveSnapshot: {
      Bound b(update_snapshot_);
      return done(b.Text(1, w.session_id).Blob(2, w.bytes).Step(), update_snapshot_, "saving a snapshot");
    }
    case StoreWrite::Kind::kSaveSummary: {
      Bound b(update_summary_);
      return done(b.Text(1, w.session_id).Blob(2, w.bytes).Step(), update_summary_, "saving a summary");
    }
    case StoreWrite::Kind::kDeleteSession: {
      {
        Bound b(delete_batches_);
        RETURN_IF_ERROR(done(b.Text(1, w.session_id).Step(), nullptr, "deleting batches"));
      }
      Bound b(delete_session_);
      return done(b.Text(1, w.session_id).Step(), delete_session_, "deleting a session");
    }
  }
  return absl::InternalError("unknown store write");
}

absl::Status SqliteSessionStore::Commit(absl::Span<const StoreWrite> writes) {
  std::lock_guard<std::mutex> lock(write_mu_);
  {
    Bound b(begin_);
    if (const int rc = b.Step(); rc != SQLITE_DONE) return StoreError(rc, writer_, path_, "beginning a transaction");
  }
  absl::Status status;
  for (const StoreWrite& w : writes) {
    status = Apply(w);
    if (!status.ok()) break;
  }
  if (status.ok()) {
    Bound b(commit_);
    if (const int rc = b.Step(); rc == SQLITE_DONE)
      return absl::OkStatus();
    else
      status = StoreError(rc, writer_, path_, "committing");
  }
  if (sqlite3_get_autocommit(writer_) == 0) {
    Bound b(rollback_);
    b.Step();
  }
  return status;
}

absl::StatusOr<std::vector<StoredSession>> SqliteSessionStore::LoadSessions() {
  ASSIGN_OR_RETURN(sqlite3 * reader, OpenConnection(path_, SQLITE_OPEN_READONLY));
  const std::unique_ptr<sqlite3, int (*)(sqlite3*)> closer(reader, sqlite3_close);
  sqlite3_stmt* s = nullptr;
  int rc =
      sqlite3_prepare_v2(reader, "SELECT id, config, snapshot, summary FROM sessions ORDER BY id", -1, &s, nullptr);
  if (rc != SQLITE_OK) return StoreError(rc, reader, path_, "reading sessions");
  std::vector<StoredSession> out;
  while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
    StoredSession session;
    session.session_id = Column(s, 0);
    session.config = Column(s, 1);
    if (sqlite3_column_type(s, 2) != SQLITE_NULL) session.snapshot = Column(s, 2);
    if (sqlite3_column_type(s, 3) != SQLITE_NULL) session.summary = Column(s, 3);
    out.push_back(std::move(session));
  }
  sqlite3_finalize(s);
  if (rc != SQLITE_DONE) return StoreError(rc, reader, path_, "reading sessions");
  return out;
}

absl::Status SqliteSessionStore::ReadBatches(const std::string& session_id,
                                             const std::function<absl::Status(const StoredBatch&)>& visit) {
  // A connection of its own: readers (recovery runs several) do not wait for one another.
  ASSIGN_OR_RETURN(sqlite3 * reader, OpenConnection(path_, SQLITE_OPEN_READONLY));
  const std::unique_ptr<sqlite3, int (*)(sqlite3*)> closer(reader, sqlite3_close);
  sqlite3_stmt* s = nullptr;
  int rc = sqlite3_prepare_v2(
      reader, "SELECT stream_id, sequence, payload FROM batches WHERE session_id = ?1 ORDER BY rowid", -1, &s, nullptr);
  if (rc != SQLITE_OK) return StoreError(rc, reader, path_, "reading batches");
  sqlite3_bind_text(s, 1, session_id.data(), static_cast<int>(session_id.size()), SQLITE_STATIC);
  absl::Status status;
  StoredBatch batch;
  while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
    batch.stream_id = Column(s, 0);
    batch.sequence = static_cast<uint64_t>(sqlite3_column_int64(s, 1));
    batch.payload = Column(s, 2);
    status = visit(batch);
    if (!status.ok()) break;
  }
  sqlite3_finalize(s);
  if (!status.ok()) return status;
  if (rc != SQLITE_DONE)
    return StoreError(rc, reader, path_, absl::StrFormat("reading batches of session %s", session_id));
  return absl::OkStatus();
}

uint64_t SqliteSessionStore::SizeBytes() const {
  uint64_t total = 0;
  for (const std::string& file : {path_, path_ + "-wal"}) {
    std::error_code error;
    const uintmax_t size = std::filesystem::file_size(file, error);
    if (!error) total += size;
  }
  return total;
}

}  // namespace starref
