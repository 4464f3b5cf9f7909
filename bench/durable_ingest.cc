// durable_ingest — what durability costs (issues 5 and 7): the real service on loopback over each
// store engine in the same run — memory (the baseline: nothing survives a restart), SQLite with
// synchronous=FULL (the default: an fsync before every acknowledgement) and synchronous=NORMAL,
// and PostgreSQL (the store replicas share) when given its URI.
//
//   durable_ingest [PASSES] [ROUNDS] [DIR] [POSTGRES_URI]   (defaults 4, 3, a fresh folder under /tmp)
//
// For each engine: samples/s at 100 samples a batch on one stream and on 8 streams at once (the
// median of ROUNDS interleaved rounds), the ratio to memory (target: SQLite ≥ 50%), the duration
// of the store's transactions (p50/p99) with the batches each group commit carried, and the
// latency from sending a batch to its acknowledgement with one batch in flight (p50/p99).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "bench/load_common.h"
#include "grpcpp/grpcpp.h"
#include "server/commit_queue.h"
#include "server/memory_store.h"
#include "server/postgres_store.h"
#include "server/service.h"
#include "server/session_registry.h"
#include "server/sqlite_store.h"

namespace starref {
namespace {

// Times every transaction of the engine it wraps.
class TimedStore final : public SessionStore {
 public:
  explicit TimedStore(std::unique_ptr<SessionStore> inner) : inner_(std::move(inner)) {}
  absl::Status Commit(absl::Span<const StoreWrite> writes) override {
    const auto start = Clock::now();
    absl::Status s = inner_->Commit(writes);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    std::lock_guard<std::mutex> lock(mu_);
    commit_ms_.push_back(ms);
    writes_ += writes.size();
    return s;
  }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override { return inner_->LoadSessions(); }
  absl::Status ReadBatches(const std::string& id,
                           const std::function<absl::Status(const StoredBatch&)>& visit) override {
    return inner_->ReadBatches(id, visit);
  }
  std::string Describe() const override { return inner_->Describe(); }
  absl::StatusOr<std::optional<StoredSession>> LoadSession(const std::string& id) override {
    return inner_->LoadSession(id);
  }
  bool shared() const override { return inner_->shared(); }
  absl::StatusOr<uint64_t> TakeLease(const std::string& id, uint64_t held) override {
    return inner_->TakeLease(id, held);
  }
  void ReleaseLeases() override { inner_->ReleaseLeases(); }
  absl::StatusOr<std::map<std::string, uint64_t>> LeaseEpochs() override { return inner_->LeaseEpochs(); }
  double lease_seconds() const override { return inner_->lease_seconds(); }

  struct Figures {
    double p50_ms = 0, p99_ms = 0, writes_per_commit = 0;
  };
  Figures Take() {
    std::lock_guard<std::mutex> lock(mu_);
    std::sort(commit_ms_.begin(), commit_ms_.end());
    Figures f{Percentile(commit_ms_, 0.5), Percentile(commit_ms_, 0.99),
              commit_ms_.empty() ? 0 : static_cast<double>(writes_) / static_cast<double>(commit_ms_.size())};
    commit_ms_.clear();
    writes_ = 0;
    return f;
  }

 private:
  std::unique_ptr<SessionStore> inner_;
  std::mutex mu_;
  std::vector<double> commit_ms_;
  size_t writes_ = 0;
};

// One engine behind the real service on its own port.
struct Target {
  std::string name;
  std::unique_ptr<TimedStore> timed;  // outlives the queue
  std::unique_ptr<CommitQueue> queue;
  std::unique_ptr<SessionRegistry> registry;
  std::unique_ptr<StarrefServiceImpl> service;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::unique_ptr<v1::StarrefService::Stub> stub;
  std::vector<double> one_stream, eight_streams;  // samples/s per round
  TimedStore::Figures one_commit, eight_commit;
  double ack_p50_us = 0, ack_p99_us = 0;
};

std::unique_ptr<Target> Start(const std::string& name, std::unique_ptr<SessionStore> engine) {
  auto t = std::make_unique<Target>();
  t->name = name;
  t->timed = std::make_unique<TimedStore>(std::move(engine));
  t->queue = std::make_unique<CommitQueue>(t->timed.get());
  t->registry = std::make_unique<SessionRegistry>(t->queue.get(), 100000, nullptr);
  t->service = std::make_unique<StarrefServiceImpl>(t->registry.get(), ServiceLimits{}, nullptr);
  grpc::ServerBuilder b;
  b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &t->port);
  b.RegisterService(t->service.get());
  t->server = b.BuildAndStart();
  t->stub = v1::StarrefService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(t->port), grpc::InsecureChannelCredentials()));
  return t;
}

double Parallel(Target& t, const std::vector<v1::SampleBatch>& batches, int streams) {
  std::vector<std::thread> threads;
  const auto start = Clock::now();
  for (int s = 0; s < streams; ++s) {
    threads.emplace_back([&] {
      grpc::ChannelArguments a;
      a.SetInt("grpc.use_local_subchannel_pool", 1);  // a connection of its own
      auto own = v1::StarrefService::NewStub(
          grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(t.port), grpc::InsecureChannelCredentials(), a));
      Stream(own.get(), NewSession(own.get(), 10), batches);
    });
  }
  for (std::thread& th : threads) th.join();
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int passes = IntArg(argc, argv, 1, 4);
  const int rounds = IntArg(argc, argv, 2, 3);
  const std::filesystem::path dir =
      argc > 3 ? std::filesystem::path(argv[3])
               : std::filesystem::temp_directory_path() / ("starref-durable-ingest-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "full");
  std::filesystem::create_directories(dir / "normal");

  std::vector<std::unique_ptr<Target>> targets;
  targets.push_back(Start("memory (baseline)", std::make_unique<MemorySessionStore>()));
  for (const auto& [name, sync] : {std::pair{"full", StoreSync::kFull}, std::pair{"normal", StoreSync::kNormal}}) {
    absl::StatusOr<std::unique_ptr<SqliteSessionStore>> s =
        SqliteSessionStore::Open((dir / name).string(), {.sync = sync});
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.status().ToString().c_str());
      return 1;
    }
    targets.push_back(
        Start(std::string("sqlite synchronous=") + (sync == StoreSync::kFull ? "FULL" : "NORMAL"), std::move(*s)));
  }
  if (argc > 4) {
    absl::StatusOr<std::unique_ptr<PostgresSessionStore>> pg =
        PostgresSessionStore::Open({.uri = argv[4], .replica_id = "bench", .lease_s = 5});
    if (!pg.ok()) {
      std::fprintf(stderr, "%s\n", pg.status().ToString().c_str());
      return 1;
    }
    targets.push_back(Start("postgres (fsync on)", std::move(*pg)));
  }

  const IngestLoad load = MakeIngestLoad(passes);
  const std::vector<v1::SampleBatch>& batches = load.batches;
  const std::vector<v1::SampleBatch>& small = load.small;
  const double samples = load.samples;
  constexpr int kStreams = 8;

  for (int r = 0; r < rounds; ++r) {  // interleaved, so that a slow moment of the machine hits all
    for (auto& t : targets) {
      t->one_stream.push_back(samples / Stream(t->stub.get(), NewSession(t->stub.get(), 10), batches));
      t->one_commit = t->timed->Take();
      t->eight_streams.push_back(kStreams * samples / Parallel(*t, batches, kStreams));
      t->eight_commit = t->timed->Take();
    }
  }
  for (auto& t : targets) {
    std::tie(t->ack_p50_us, t->ack_p99_us) = AckLatencyUs(t->stub.get(), small);
    t->timed->Take();
  }

  const double base_one = Median(targets[0]->one_stream), base_eight = Median(targets[0]->eight_streams);
  std::printf("ingest at 100 samples a batch, %.0f samples a stream, median of %d rounds:\n", samples, rounds);
  std::printf("%-28s %14s %7s %20s %14s %7s %20s %22s\n", "engine", "1 stream /s", "ratio", "commit p50/p99 ms",
              "8 streams /s", "ratio", "commit p50/p99 ms", "batch->ack p50/p99 us");
  for (auto& t : targets) {
    std::printf("%-28s %14.0f %6.0f%% %9.3f/%-7.3f(%3.0f) %14.0f %6.0f%% %9.3f/%-7.3f(%3.0f) %13.0f/%-8.0f\n",
                t->name.c_str(), Median(t->one_stream), 100 * Median(t->one_stream) / base_one, t->one_commit.p50_ms,
                t->one_commit.p99_ms, t->one_commit.writes_per_commit, Median(t->eight_streams),
                100 * Median(t->eight_streams) / base_eight, t->eight_commit.p50_ms, t->eight_commit.p99_ms,
                t->eight_commit.writes_per_commit, t->ack_p50_us, t->ack_p99_us);
  }
  std::printf("(n): writes a group commit carried on average. Target: SQLite >= 50%% of memory.\n");
  for (auto& t : targets) t->server->Shutdown();
  std::filesystem::remove_all(dir);
  return 0;
}
