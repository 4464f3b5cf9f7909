// The SessionStore contract, run against every engine, and what only SQLite promises: a database
// that outlives the process, a size limit that fails loudly and keeps what was committed, and
// refusals (a second server, a corrupt or foreign file) that name the file.
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "libpq-fe.h"
#include "server/memory_store.h"
#include "server/postgres_store.h"
#include "server/sqlite_store.h"
#include "sqlite3.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;

using ::testing::HasSubstr;
using Kind = StoreWrite::Kind;

std::string ScratchDir(const std::string& name) {
  const std::string dir = absl::StrCat(STARREF_BINARY_DIR, "/test-scratch/session_store/", name, "-", ::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// The lease a shared store gives the creator of a session (embedded stores have none to check).
constexpr uint64_t kEpoch = 1;

StoreWrite Create(const std::string& id, const std::string& config) {
  return {.kind = Kind::kCreateSession, .session_id = id, .bytes = config};
}
StoreWrite Append(const std::string& id, const std::string& stream, uint64_t seq, const std::string& payload) {
  return {.kind = Kind::kAppendBatch,
          .session_id = id,
          .stream_id = stream,
          .sequence = seq,
          .bytes = payload,
          .lease_epoch = kEpoch};
}

std::vector<StoredBatch> Batches(SessionStore& store, const std::string& id) {
  std::vector<StoredBatch> out;
  EXPECT_TRUE(store
                  .ReadBatches(id,
                               [&](const StoredBatch& b) {
                                 out.push_back(b);
                                 return absl::OkStatus();
                               })
                  .ok());
  return out;
}

std::vector<std::string> Keys(const std::vector<StoredBatch>& batches) {
  std::vector<std::string> out;
  for (const StoredBatch& b : batches) out.push_back(absl::StrCat(b.stream_id, "#", b.sequence, "=", b.payload));
  return out;
}

struct Engine {
  std::string name;
  std::function<std::unique_ptr<SessionStore>(const std::string& dir)> open;
};

void PrintTo(const Engine& engine, std::ostream* os) { *os << engine.name; }

class StoreContract : public ::testing::TestWithParam<Engine> {
 protected:
  void SetUp() override {
    dir_ = ScratchDir(GetParam().name);
    store_ = GetParam().open(dir_);
    ASSERT_NE(store_, nullptr);
  }
  // Each case is its own process (its own pid, its own folder): a passing one leaves nothing.
  void TearDown() override {
    store_.reset();
    if (!HasFailure()) std::filesystem::remove_all(dir_);
  }
  std::string dir_;
  std::unique_ptr<SessionStore> store_;
};

TEST_P(StoreContract, KeepsSessionsAndBatchesInCommitOrder) {
  absl::StatusOr<std::vector<StoredSession>> empty = store_->LoadSessions();
  ASSERT_THAT(empty, IsOk());
  EXPECT_TRUE(empty->empty());

  ASSERT_THAT(store_->Commit({Create("s2", "config two"), Create("s1", std::string("bin\0ary", 7))}), IsOk());
  // Two streams interleaved, sequences not sorted across them: the order of commits is kept.
  ASSERT_THAT(store_->Commit({Append("s1", "b", 1, "b1"), Append("s1", "", 1, "a1")}), IsOk());
  ASSERT_THAT(store_->Commit({Append("s1", "", 2, "a2")}), IsOk());
  ASSERT_THAT(store_->Commit({Append("s2", "", 7, "x7"), Append("s1", "b", 2, "b2")}), IsOk());
  ASSERT_THAT(store_->Commit({StoreWrite{}}), IsOk());  // kNone

  EXPECT_THAT(Keys(Batches(*store_, "s1")), ::testing::ElementsAre("b#1=b1", "#1=a1", "#2=a2", "b#2=b2"));
  EXPECT_THAT(Keys(Batches(*store_, "s2")), ::testing::ElementsAre("#7=x7"));
  EXPECT_TRUE(Batches(*store_, "unknown").empty());

  absl::StatusOr<std::vector<StoredSession>> sessions = store_->LoadSessions();
  ASSERT_THAT(sessions, IsOk());
  ASSERT_EQ(sessions->size(), 2u);
  EXPECT_EQ((*sessions)[0].session_id, "s1");  // id order
  EXPECT_EQ((*sessions)[0].config, std::string("bin\0ary", 7));
  EXPECT_FALSE((*sessions)[0].snapshot.has_value());
  EXPECT_FALSE((*sessions)[0].summary.has_value());
  EXPECT_EQ((*sessions)[1].config, "config two");
}

TEST_P(StoreContract, SnapshotIsReplacedAndSummaryFinalises) {
  ASSERT_THAT(store_->Commit({Create("s", "c")}), IsOk());
  ASSERT_TRUE(
      store_->Commit({{.kind = Kind::kSaveSnapshot, .session_id = "s", .bytes = "first", .lease_epoch = kEpoch}}).ok());
  ASSERT_TRUE(
      store_->Commit({{.kind = Kind::kSaveSnapshot, .session_id = "s", .bytes = "second", .lease_epoch = kEpoch}})
          .ok());
  ASSERT_TRUE(
      store_->Commit({{.kind = Kind::kSaveSummary, .session_id = "s", .bytes = "done", .lease_epoch = kEpoch}}).ok());
  absl::StatusOr<std::vector<StoredSession>> sessions = store_->LoadSessions();
  ASSERT_THAT(sessions, IsOk());
  ASSERT_EQ(sessions->size(), 1u);
  EXPECT_EQ((*sessions)[0].snapshot, "second");
  EXPECT_EQ((*sessions)[0].summary, "done");
}

TEST_P(StoreContract, ACommitIsAllOrNone) {
  ASSERT_THAT(store_->Commit({Create("s", "c"), Append("s", "", 1, "one")}), IsOk());
  // A group whose last write is a duplicate key: the valid writes before it do not land either.
  const absl::Status dup = store_->Commit({Append("s", "", 2, "two"), Create("t", "c"), Append("s", "", 1, "again")});
  EXPECT_EQ(dup.code(), absl::StatusCode::kAlreadyExists) << dup;
  EXPECT_THAT(Keys(Batches(*store_, "s")), ::testing::ElementsAre("#1=one"));
  absl::StatusOr<std::vector<StoredSession>> sessions = store_->LoadSessions();
  ASSERT_THAT(sessions, IsOk());
  EXPECT_EQ(sessions->size(), 1u);

  const absl::Status orphan = store_->Commit({Append("s", "", 2, "two"), Append("nobody", "", 1, "x")});
  EXPECT_EQ(orphan.code(), absl::StatusCode::kNotFound) << orphan;
  EXPECT_THAT(std::string(orphan.message()), HasSubstr("nobody"));
  EXPECT_EQ(Batches(*store_, "s").size(), 1u);

  EXPECT_EQ(store_->Commit({Create("s", "again")}).code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->Commit({{.kind = Kind::kSaveSummary, .session_id = "nobody", .bytes = "x", .lease_epoch = kEpoch}})
                .code(),
            absl::StatusCode::kNotFound);
  // The same sequence on another stream is another batch.
  EXPECT_THAT(store_->Commit({Append("s", "other", 1, "o1")}), IsOk());
}

TEST_P(StoreContract, TheSameBatchAgainIsAlreadyStored) {
  // A commit whose success was not reported is retried: the identical batch is not a conflict,
  // and it is not stored twice.
  ASSERT_THAT(store_->Commit({Create("s", "c"), Append("s", "", 1, "one")}), IsOk());
  const absl::Status again = store_->Commit({Append("s", "", 1, "one"), Append("s", "", 2, "two")});
  EXPECT_THAT(again, IsOk());
  EXPECT_THAT(Keys(Batches(*store_, "s")), ::testing::ElementsAre("#1=one", "#2=two"));
}

TEST_P(StoreContract, DeleteRemovesTheSessionAndItsBatches) {
  ASSERT_THAT(store_->Commit({Create("gone", "c"), Append("gone", "", 1, "x"), Create("kept", "k")}), IsOk());
  ASSERT_THAT(store_->Commit({Append("kept", "", 1, "y")}), IsOk());
  ASSERT_THAT(store_->Commit({{.kind = Kind::kDeleteSession, .session_id = "gone", .lease_epoch = kEpoch}}), IsOk());
  absl::StatusOr<std::vector<StoredSession>> sessions = store_->LoadSessions();
  ASSERT_THAT(sessions, IsOk());
  ASSERT_EQ(sessions->size(), 1u);
  EXPECT_EQ((*sessions)[0].session_id, "kept");
  EXPECT_TRUE(Batches(*store_, "gone").empty());
  EXPECT_EQ(Batches(*store_, "kept").size(), 1u);
  EXPECT_EQ(store_->Commit({Append("gone", "", 2, "late")}).code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreContract, ReadingStopsAtTheVisitorsError) {
  ASSERT_THAT(store_->Commit({Create("s", "c"), Append("s", "", 1, "a"), Append("s", "", 2, "b")}), IsOk());
  int seen = 0;
  const absl::Status s = store_->ReadBatches("s", [&](const StoredBatch&) {
    ++seen;
    return absl::DataLossError("stop here");
  });
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(seen, 1);
}

TEST_P(StoreContract, ManyBatchesAndOneLargerThanAnyBlockReadBackByteForByte) {
  // Thousands of batch-sized payloads (the memory engine keeps them in blocks that grow to
  // 8 MiB) and one of 9 MiB, with every byte value, in a session created in the same commit.
  std::vector<StoreWrite> writes = {Create("s", "c")};
  std::vector<std::string> payloads;
  for (uint64_t seq = 1; seq <= 3000; ++seq) {
    std::string p(6000 + seq % 500, '\0');
    for (size_t i = 0; i < p.size(); ++i) p[i] = static_cast<char>((i * 31 + seq) & 0xff);
    payloads.push_back(p);
  }
  std::string large(9u << 20, '\0');
  for (size_t i = 0; i < large.size(); ++i) large[i] = static_cast<char>((i * 7) & 0xff);
  payloads.insert(payloads.begin() + 1500, large);
  for (size_t k = 0; k < payloads.size(); ++k) writes.push_back(Append("s", "", k + 1, payloads[k]));
  ASSERT_THAT(store_->Commit(writes), IsOk());
  const std::vector<StoredBatch> read = Batches(*store_, "s");
  ASSERT_EQ(read.size(), payloads.size());
  for (size_t k = 0; k < read.size(); ++k) {
    ASSERT_EQ(read[k].sequence, k + 1);
    ASSERT_EQ(read[k].payload, payloads[k]) << "batch " << k + 1;
  }
}

// A fresh database on the fixture's PostgreSQL (tests/postgres_fixture) for every test.
std::string FreshPostgresDatabase() {
  const char* uri_file = std::getenv("STARREF_TEST_POSTGRES");
  if (uri_file == nullptr) {
    ADD_FAILURE() << "STARREF_TEST_POSTGRES is not set: run this test through ctest (fixture postgres)";
    return "";
  }
  std::ifstream in(uri_file);
  std::string base;
  std::getline(in, base);
  static int n = 0;
  const std::string name = absl::StrCat("contract_", ::getpid(), "_", ++n);
  PGconn* admin = PQconnectdb((base + "postgres").c_str());
  EXPECT_EQ(PQstatus(admin), CONNECTION_OK) << PQerrorMessage(admin);
  PGresult* r = PQexec(admin, absl::StrCat("CREATE DATABASE ", name).c_str());
  EXPECT_EQ(PQresultStatus(r), PGRES_COMMAND_OK) << PQresultErrorMessage(r);
  PQclear(r);
  PQfinish(admin);
  return base + name;
}

std::unique_ptr<PostgresSessionStore> OpenPostgres(const std::string& uri, const std::string& replica, double lease_s) {
  absl::StatusOr<std::unique_ptr<PostgresSessionStore>> store =
      PostgresSessionStore::Open({.uri = uri, .replica_id = replica, .lease_s = lease_s});
  EXPECT_THAT(store, IsOk());
  return store.ok() ? std::move(*store) : nullptr;
}

std::unique_ptr<SessionStore> OpenSqlite(const std::string& dir, SqliteStoreOptions options) {
  absl::StatusOr<std::unique_ptr<SqliteSessionStore>> store = SqliteSessionStore::Open(dir, options);
  EXPECT_THAT(store, IsOk());
  return store.ok() ? std::move(*store) : nullptr;
}

INSTANTIATE_TEST_SUITE_P(
    Engines, StoreContract,
    ::testing::Values(
        Engine{"memory", [](const std::string&) { return std::make_unique<MemorySessionStore>(); }},
        Engine{"sqlite_full", [](const std::string& dir) { return OpenSqlite(dir, {}); }},
        Engine{"sqlite_normal", [](const std::string& dir) { return OpenSqlite(dir, {.sync = StoreSync::kNormal}); }},
        Engine{"postgres", [](const std::string&) { return OpenPostgres(FreshPostgresDatabase(), "a", 5); }}),
    [](const ::testing::TestParamInfo<Engine>& param) { return param.param.name; });

TEST(MemoryStore, AReadInProgressKeepsItsBatchesWhenTheSessionIsDeleted) {
  MemorySessionStore store;
  ASSERT_TRUE(store
                  .Commit({Create("s", "c"), Append("s", "", 1, std::string(70000, 'a')),
                           Append("s", "", 2, std::string(70000, 'b'))})
                  .ok());
  std::vector<std::string> seen;
  ASSERT_TRUE(store
                  .ReadBatches("s",
                               [&](const StoredBatch& b) {
                                 if (seen.empty()) {
                                   EXPECT_THAT(store.Commit({{.kind = Kind::kDeleteSession, .session_id = "s"}}),
                                               IsOk());
                                 }
                                 seen.push_back(b.payload);
                                 return absl::OkStatus();
                               })
                  .ok());
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[1], std::string(70000, 'b'));
  EXPECT_TRUE(Batches(store, "s").empty());
}

TEST(SqliteStore, TheDatabaseOutlivesTheStore) {
  const std::string dir = ScratchDir("reopen");
  {
    std::unique_ptr<SessionStore> store = OpenSqlite(dir, {});
    ASSERT_THAT(store->Commit({Create("s", "c"), Append("s", "", 1, "a")}), IsOk());
  }
  std::unique_ptr<SessionStore> store = OpenSqlite(dir, {});
  ASSERT_NE(store, nullptr);
  EXPECT_THAT(Keys(Batches(*store, "s")), ::testing::ElementsAre("#1=a"));
  EXPECT_THAT(store->Describe(), HasSubstr(dir + "/starref.db"));
  EXPECT_THAT(store->Describe(), HasSubstr("synchronous=FULL"));
}

TEST(SqliteStore, AFullDatabaseFailsLoudlyAndKeepsWhatWasCommitted) {
  const std::string dir = ScratchDir("full");
  constexpr uint64_t kLimit = 256 << 10;
  std::unique_ptr<SessionStore> store = OpenSqlite(dir, {.max_bytes = kLimit});
  ASSERT_NE(store, nullptr);
  ASSERT_THAT(store->Commit({Create("s", "c")}), IsOk());
  const std::string payload(16 << 10, 'p');
  uint64_t committed = 0;
  absl::Status full;
  for (uint64_t seq = 1; seq <= 100 && full.ok(); ++seq) {
    full = store->Commit({Append("s", "", seq, payload + std::to_string(seq))});
    if (full.ok()) committed = seq;
  }
  EXPECT_EQ(full.code(), absl::StatusCode::kUnavailable) << full;
  EXPECT_THAT(std::string(full.message()), HasSubstr(dir + "/starref.db"));
  EXPECT_THAT(std::string(full.message()), HasSubstr("full"));
  // 256 KiB hold at most 16 batches of 16 KiB; pages for the table and index take some room.
  EXPECT_GE(committed, 8u);
  EXPECT_LT(committed, 16u);
  // Still readable and still writable in small pieces; everything committed is there.
  EXPECT_EQ(Batches(*store, "s").size(), committed);
  EXPECT_TRUE(
      store->Commit({{.kind = Kind::kSaveSnapshot, .session_id = "s", .bytes = "small", .lease_epoch = kEpoch}}).ok());
  store.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2((dir + "/starref.db").c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* check = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &check, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(check), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(check, 0)), "ok");
  sqlite3_finalize(check);
  sqlite3_close(db);
  // Without the limit the flight goes on.
  store = OpenSqlite(dir, {});
  EXPECT_THAT(store->Commit({Append("s", "", committed + 1, payload)}), IsOk());
  EXPECT_EQ(Batches(*store, "s").size(), committed + 1);
}

TEST(SqliteStore, ASecondStoreOnTheSameDirectoryIsRefused) {
  const std::string dir = ScratchDir("locked");
  std::unique_ptr<SessionStore> first = OpenSqlite(dir, {});
  ASSERT_NE(first, nullptr);
  absl::StatusOr<std::unique_ptr<SqliteSessionStore>> second = SqliteSessionStore::Open(dir, {});
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr(dir + "/starref.lock"));
  first.reset();  // the lock goes with the store
  EXPECT_THAT(SqliteSessionStore::Open(dir, {}), IsOk());
}

TEST(SqliteStore, ACorruptOrForeignFileIsRefusedNamingIt) {
  const std::string dir = ScratchDir("corrupt");
  {
    std::ofstream junk(dir + "/starref.db", std::ios::binary);
    for (int i = 0; i < 200; ++i) junk << "not a database at all ";
  }
  absl::StatusOr<std::unique_ptr<SqliteSessionStore>> corrupt = SqliteSessionStore::Open(dir, {});
  ASSERT_FALSE(corrupt.ok());
  EXPECT_THAT(std::string(corrupt.status().message()), HasSubstr(dir + "/starref.db"));

  const std::string foreign_dir = ScratchDir("foreign");
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((foreign_dir + "/starref.db").c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE other (x); PRAGMA user_version = 7;", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  absl::StatusOr<std::unique_ptr<SqliteSessionStore>> foreign = SqliteSessionStore::Open(foreign_dir, {});
  ASSERT_FALSE(foreign.ok());
  EXPECT_THAT(std::string(foreign.status().message()), HasSubstr(foreign_dir + "/starref.db"));
  EXPECT_THAT(std::string(foreign.status().message()), HasSubstr("7"));
}

// Two servers on one database: who writes a session, and what a server that lost it may not do.
class PostgresLeases : public ::testing::Test {
 protected:
  static constexpr double kLeaseS = 1.0;  // long enough that a loaded CI machine renews in time
  void SetUp() override {
    const std::string uri = FreshPostgresDatabase();
    a_ = OpenPostgres(uri, "a", kLeaseS);
    b_ = OpenPostgres(uri, "b", kLeaseS);
    ASSERT_NE(a_, nullptr);
    ASSERT_NE(b_, nullptr);
    ASSERT_THAT(a_->Commit({Create("s", "c")}), IsOk());  // a: epoch 1, free until a writes under it
    ASSERT_THAT(a_->Commit({Append("s", "", 1, "one")}), IsOk());
  }
  static StoreWrite AppendAt(uint64_t epoch, uint64_t seq) {
    StoreWrite w = Append("s", "", seq, absl::StrCat("batch ", seq));
    w.lease_epoch = epoch;
    return w;
  }
  static void WaitOutLease() { std::this_thread::sleep_for(std::chrono::duration<double>(kLeaseS * 1.5)); }
  std::unique_ptr<PostgresSessionStore> a_, b_;
};

TEST_F(PostgresLeases, ALeaseIsTakenOnlyOnceItEndsAndTheOldHolderIsFenced) {
  EXPECT_TRUE(a_->shared());
  const absl::StatusOr<uint64_t> early = b_->TakeLease("s");
  ASSERT_EQ(early.status().code(), absl::StatusCode::kUnavailable) << early.status();
  EXPECT_THAT(std::string(early.status().message()), HasSubstr("written by server a (lease epoch 1)"));
  EXPECT_THAT(std::string(early.status().message()), HasSubstr("retry in"));
  EXPECT_EQ(b_->TakeLease("nobody").status().code(), absl::StatusCode::kNotFound);
  // A session nobody has written yet is free at once, whoever created it.
  ASSERT_THAT(a_->Commit({Create("fresh", "c")}), IsOk());
  const absl::StatusOr<uint64_t> fresh = b_->TakeLease("fresh");
  ASSERT_THAT(fresh, IsOk());
  EXPECT_EQ(*fresh, 2u);

  WaitOutLease();
  const absl::StatusOr<uint64_t> taken = b_->TakeLease("s");
  ASSERT_THAT(taken, IsOk());
  EXPECT_EQ(*taken, 2u);
  // a, unaware, writes under epoch 1: refused, marked so that its session stops; nothing lands.
  const absl::Status fenced = a_->Commit({AppendAt(1, 2)});
  EXPECT_EQ(fenced.code(), absl::StatusCode::kUnavailable) << fenced;
  EXPECT_TRUE(fenced.GetPayload(kLeaseLostPayload).has_value());
  EXPECT_THAT(std::string(fenced.message()), HasSubstr("no longer holds its lease (epoch 1)"));
  EXPECT_THAT(b_->Commit({AppendAt(2, 2)}), IsOk());
  EXPECT_THAT(Keys(Batches(*a_, "s")), ::testing::ElementsAre("#1=one", "#2=batch 2"));
  // Within one group, the fenced session's writes fail the group (the commit queue then retries
  // each write alone).
  EXPECT_EQ(a_->Commit({AppendAt(1, 3)}).code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(Batches(*b_, "s").size(), 2u);
}

TEST_F(PostgresLeases, WritesRenewTheLeaseAndReleaseHandsItOverAtOnce) {
  // a keeps writing for three leases: b cannot take the session meanwhile.
  for (uint64_t seq = 2; seq <= 10; ++seq) {
    ASSERT_THAT(a_->Commit({AppendAt(1, seq)}), IsOk());
    EXPECT_EQ(b_->TakeLease("s").status().code(), absl::StatusCode::kUnavailable);
    std::this_thread::sleep_for(std::chrono::duration<double>(kLeaseS / 3));
  }
  // Giving up one session's lease (its last stream closed) lets b take that one at once.
  ASSERT_THAT(a_->Commit({Create("other", "c")}), IsOk());
  ASSERT_THAT(a_->Commit({Append("other", "", 1, "o")}), IsOk());
  EXPECT_EQ(b_->TakeLease("other").status().code(), absl::StatusCode::kUnavailable);
  ASSERT_THAT(a_->Commit({{.kind = Kind::kReleaseLease, .session_id = "other", .lease_epoch = 1}}), IsOk());
  const absl::StatusOr<uint64_t> other = b_->TakeLease("other");
  ASSERT_THAT(other, IsOk());
  // a writes "s" again first: the commits above may take most of a lease on a loaded machine.
  ASSERT_THAT(a_->Commit({AppendAt(1, 11)}), IsOk());
  EXPECT_EQ(b_->TakeLease("s").status().code(), absl::StatusCode::kUnavailable);  // still a's
  a_->ReleaseLeases();                                                            // a graceful stop
  const absl::StatusOr<uint64_t> taken = b_->TakeLease("s");
  ASSERT_THAT(taken, IsOk());
  EXPECT_EQ(*taken, 2u);
  // The holder may take its own lease again: a new epoch, fencing its earlier copy.
  const absl::StatusOr<uint64_t> again = b_->TakeLease("s");
  ASSERT_THAT(again, IsOk());
  EXPECT_EQ(*again, 3u);
  EXPECT_EQ(b_->Commit({AppendAt(2, 12)}).code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(b_->Commit({AppendAt(3, 12)}), IsOk());
}

TEST_F(PostgresLeases, EveryServerSeesEverySession) {
  ASSERT_THAT(b_->Commit({Create("t", "made by b")}), IsOk());
  absl::StatusOr<std::optional<StoredSession>> t = a_->LoadSession("t");
  ASSERT_TRUE(t.ok() && t->has_value()) << t.status();
  EXPECT_EQ((*t)->config, "made by b");
  absl::StatusOr<std::optional<StoredSession>> none = a_->LoadSession("nobody");
  ASSERT_THAT(none, IsOk());
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(a_->LoadSessions()->size(), 2u);
  // A write without a lease is a bug in the caller, refused rather than let through.
  StoreWrite unleased = Append("s", "", 2, "x");
  unleased.lease_epoch = 0;
  EXPECT_EQ(a_->Commit({unleased}).code(), absl::StatusCode::kFailedPrecondition);
}

TEST(PostgresStore, AServerThatCannotBeReachedIsNamed) {
  absl::StatusOr<std::unique_ptr<PostgresSessionStore>> store = PostgresSessionStore::Open(
      {.uri = "postgres://starref@127.0.0.1:1/nowhere?connect_timeout=2", .replica_id = "a", .lease_s = 5});
  ASSERT_EQ(store.status().code(), absl::StatusCode::kUnavailable) << store.status();
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("127.0.0.1:1/nowhere"));
}

}  // namespace
}  // namespace starref
