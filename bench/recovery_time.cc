// recovery_time — how long starref-server takes to start on a store holding many flights
// (every session back, each active one's estimator rebuilt by replaying its batches).
//
//   recovery_time [FLIGHTS] [HOURS] [THREADS] [DIR]   (defaults 100, 1, 2, a fresh folder under /tmp)
//
// Writes FLIGHTS active sessions of HOURS each (25 Hz IHDST + 100 Hz INS in batches of 250, as
// `starref stream` sends them) straight into a SQLite store, then measures in the same run the
// baseline — reading and decoding every stored batch — and SessionRegistry::Recover with THREADS
// threads (the server's --recovery-threads), with the resident memory it leaves.
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "bench/load_common.h"
#include "core/status_macros.h"
#include "server/commit_queue.h"
#include "server/session_registry.h"
#include "server/sqlite_store.h"

namespace starref {
namespace {

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

absl::Status Write(const std::string& dir, int flights, const std::vector<std::string>& batches) {
  ASSIGN_OR_RETURN(std::unique_ptr<SqliteSessionStore> store,
                   SqliteSessionStore::Open(dir, {.sync = StoreSync::kNormal}));
  v1::SessionConfig config;
  config.set_time_scale(v1::TIME_SCALE_TAI);
  config.mutable_earth_orientation()->set_dut1_s(0);
  for (int f = 0; f < flights; ++f) {
    const std::string id = absl::StrFormat("s%010d-%016x", f + 1, 0x5eed0000 + f);
    config.set_flight_id(absl::StrFormat("flight-%d", f + 1));
    RETURN_IF_ERROR(store->Commit(
        {{.kind = StoreWrite::Kind::kCreateSession, .session_id = id, .bytes = config.SerializeAsString()}}));
    std::vector<StoreWrite> group;
    for (size_t b = 0; b < batches.size(); ++b) {
      group.push_back(
          {.kind = StoreWrite::Kind::kAppendBatch, .session_id = id, .sequence = b + 1, .bytes = batches[b]});
      if (group.size() == 500 || b + 1 == batches.size()) {
        RETURN_IF_ERROR(store->Commit(group));
        group.clear();
      }
    }
  }
  return absl::OkStatus();
}

// The baseline: every batch read and decoded, on `threads` threads, nothing applied.
absl::StatusOr<size_t> ReadAll(const std::string& dir, int threads) {
  ASSIGN_OR_RETURN(std::unique_ptr<SqliteSessionStore> store, SqliteSessionStore::Open(dir, {}));
  ASSIGN_OR_RETURN(const std::vector<StoredSession> sessions, store->LoadSessions());
  std::atomic<size_t> next{0}, samples{0};
  const auto work = [&] {
    v1::SampleBatch batch;
    for (size_t i; (i = next.fetch_add(1)) < sessions.size();) {
      (void)store->ReadBatches(sessions[i].session_id, [&](const StoredBatch& b) {
        if (!batch.ParseFromString(b.payload)) return absl::DataLossError("batch does not parse");
        samples += batch.ihdst().time_ns_size() + batch.ins().time_ns_size();
        return absl::OkStatus();
      });
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  return samples.load();
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int flights = IntArg(argc, argv, 1, 100);
  const double hours = DoubleArg(argc, argv, 2, 1, 0.01);
  const int threads = IntArg(argc, argv, 3, 2);
  const std::filesystem::path dir =
      argc > 4 ? std::filesystem::path(argv[4])
               : std::filesystem::temp_directory_path() / ("starref-recovery-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);

  SimulationConfig c = PaperExperiment(1, 1);
  c.duration_s = hours * 3600;
  c.ihdst_rate_hz = 25;
  c.ins_rate_hz = 100;
  absl::StatusOr<SimulatedFlight> flight = SimulateFlight(c, nullptr);
  if (!flight.ok()) {
    std::fprintf(stderr, "simulate: %s\n", flight.status().ToString().c_str());
    return 1;
  }
  std::vector<std::string> batches;
  for (const v1::SampleBatch& b : Batches(*flight, 250)) batches.push_back(b.SerializeAsString());
  const size_t per_flight = flight->ihdst.size() + flight->ins.size();

  auto start = Clock::now();
  if (absl::Status s = Write(dir.string(), flights, batches); !s.ok()) {
    std::fprintf(stderr, "write: %s\n", s.ToString().c_str());
    return 1;
  }
  const double write_s = Seconds(start);
  const double db_mib = static_cast<double>(std::filesystem::file_size(dir / "starref.db")) / (1 << 20);

  start = Clock::now();
  absl::StatusOr<size_t> read = ReadAll(dir.string(), threads);
  const double read_s = Seconds(start);
  if (!read.ok()) {
    std::fprintf(stderr, "read: %s\n", read.status().ToString().c_str());
    return 1;
  }

  const long rss_before = RssKb();
  start = Clock::now();
  absl::StatusOr<std::unique_ptr<SqliteSessionStore>> store = SqliteSessionStore::Open(dir.string(), {});
  if (!store.ok()) {
    std::fprintf(stderr, "open: %s\n", store.status().ToString().c_str());
    return 1;
  }
  CommitQueue queue(store->get());
  SessionRegistry registry(&queue, 100000, nullptr);
  absl::StatusOr<RecoveryReport> report = registry.Recover(threads);
  const double recover_s = Seconds(start);
  if (!report.ok()) {
    std::fprintf(stderr, "recover: %s\n", report.status().ToString().c_str());
    return 1;
  }
  const double rss_mib = static_cast<double>(RssKb() - rss_before) / 1024;

  std::printf(
      "store: %d active flights of %.2f h (%zu samples each, %zu batches of 250), %.0f MiB, written in %.1f s\n",
      flights, hours, per_flight, batches.size(), db_mib, write_s);
  std::printf("baseline, reading and decoding every batch (%d threads): %.2f s, %zu samples\n", threads, read_s, *read);
  std::printf(
      "recovery (open + Recover, %d threads): %.2f s = %.1fx the baseline; %zu sessions, %zu samples replayed "
      "(%.0f samples/s)\n",
      threads, recover_s, recover_s / read_s, report->sessions, report->samples, report->samples / recover_s);
  std::printf("resident memory the recovered sessions hold: %.0f MiB (%.1f MiB a session)\n", rss_mib,
              rss_mib / flights);
  std::filesystem::remove_all(dir);
  return report->samples == static_cast<size_t>(flights) * per_flight ? 0 : 2;
}
