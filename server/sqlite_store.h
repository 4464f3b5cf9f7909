// sqlite_store.h — the SessionStore on SQLite (one file, DIR/starref.db, in WAL mode). One
// connection writes (Commit, one transaction at a time); every read opens its own. A lock file
// (DIR/starref.lock, flock) keeps a second server off the same directory.
#ifndef STARREF_SERVER_SQLITE_STORE_H_
#define STARREF_SERVER_SQLITE_STORE_H_

#include <memory>
#include <mutex>

#include "server/session_store.h"

struct sqlite3;
struct sqlite3_stmt;

namespace starref {

enum class StoreSync {
  kFull,    // fsync at every commit: an acknowledged batch survives a power cut (the default)
  kNormal,  // WAL without fsync at commit: survives a crash of the server, not of the machine
};

struct SqliteStoreOptions {
  StoreSync sync = StoreSync::kFull;
  uint64_t max_bytes = 0;  // 0: no limit; else the database may not grow past it (SQLITE_FULL)
};

class SqliteSessionStore final : public SessionStore {
 public:
  // Opens or creates DIR/starref.db. Refuses, naming the file, when the directory is in use by
  // another server, read-only, or the file is not a starref database.
  static absl::StatusOr<std::unique_ptr<SqliteSessionStore>> Open(const std::string& dir, SqliteStoreOptions options);
  ~SqliteSessionStore() override;

  absl::Status Commit(absl::Span<const StoreWrite> writes) override;
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override;
  absl::Status ReadBatches(const std::string& session_id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override;
  std::string Describe() const override;

  const std::string& path() const { return path_; }
  // The database and its write-ahead log.
  uint64_t SizeBytes() const override;

 private:
  SqliteSessionStore() = default;
  absl::Status Prepare();
  absl::Status Apply(const StoreWrite& w);

  std::string path_;
  SqliteStoreOptions options_;
  int lock_fd_ = -1;
  sqlite3* writer_ = nullptr;
  std::mutex write_mu_;
  sqlite3_stmt* begin_ = nullptr;
  sqlite3_stmt* commit_ = nullptr;
  sqlite3_stmt* rollback_ = nullptr;
  sqlite3_stmt* insert_session_ = nullptr;
  sqlite3_stmt* insert_batch_ = nullptr;
  sqlite3_stmt* select_batch_ = nullptr;
  sqlite3_stmt* update_snapshot_ = nullptr;
  sqlite3_stmt* update_summary_ = nullptr;
  sqlite3_stmt* delete_session_ = nullptr;
  sqlite3_stmt* delete_batches_ = nullptr;
};

}  // namespace starref

#endif  // STARREF_SERVER_SQLITE_STORE_H_
