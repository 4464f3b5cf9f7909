// ingest_load — an end-to-end load driver for starref-server's StreamSamples, on
// loopback, in one process: the real service on one port and, as the ceiling, a bare service on
// another that answers every batch with an Ack and does nothing else (the same message shapes).
//
//   ingest_load [PASSES] [ROUNDS]   (a simulated flight of PASSES × 300 s, default 8; rounds of
//                                    bare and starref in turn, default 3: the median ratio counts)
//   ingest_load PASSES ROUNDS starref|bare   (one side only, one stream, nothing else: for perf)
//
// Prints samples/s at 100 samples a batch for both and their ratio (target: starref ≥ 50% of the
// bare stream), and the latency from sending a batch (1 IHDST + 8 INS samples: 25 Hz + 200 Hz) to
// receiving the running estimate that includes it, p50 and p99 (target p99 ≤ 5 ms). With each
// figure, the process's CPU time a batch (client and server together) and, for starref, by thread:
// what the two cores were spent on.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/load_common.h"
#include "core/sim.h"
#include "grpcpp/grpcpp.h"
#include "proto/translation.h"
#include "server/memory_store.h"
#include "server/service.h"
#include "server/session_registry.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {
namespace {

// Acks every batch, nothing else: the ceiling of a bidirectional stream with these messages.
class BareService final : public v1::StarrefService::CallbackService {
  class Reactor final : public grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse> {
   public:
    Reactor() { StartRead(&request_); }
    void OnReadDone(bool ok) override {
      if (!ok) {
        Finish(grpc::Status::OK);
        return;
      }
      response_.mutable_ack()->set_highest_sequence(request_.has_batch() ? request_.batch().sequence() : 0);
      StartWrite(&response_);
    }
    void OnWriteDone(bool ok) override {
      if (!ok) {
        Finish(grpc::Status::CANCELLED);
        return;
      }
      StartRead(&request_);
    }
    void OnDone() override { delete this; }

   private:
    v1::StreamSamplesRequest request_;
    v1::StreamSamplesResponse response_;
  };

 public:
  grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* StreamSamples(
      grpc::CallbackServerContext*) override {
    return new Reactor();
  }
};

// Process CPU time (every thread, user and system), seconds.
double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// CPU seconds of this process's threads, by thread name (from /proc/self/task).
std::map<std::string, double> ThreadCpuSeconds() {
  std::map<std::string, double> out;
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream comm(task.path() / "comm"), stat(task.path() / "stat");
    std::string name, line;
    std::getline(comm, name);
    std::getline(stat, line);
    std::istringstream fields(line.substr(line.rfind(')') + 2));
    std::string f;
    double utime = 0, stime = 0;
    for (int i = 3; i <= 15 && fields >> f; ++i) {
      if (i == 14) utime = std::stod(f);
      if (i == 15) stime = std::stod(f);
    }
    out[name] += (utime + stime) / tick;
  }
  return out;
}

void PrintThreadCpu(const std::map<std::string, double>& before, const std::map<std::string, double>& after,
                    double batches) {
  for (const auto& [name, s] : after) {
    const double d = s - (before.count(name) ? before.at(name) : 0.0);
    if (d > 0) std::printf("    %-16s %6.0f us a batch\n", name.c_str(), 1e6 * d / batches);
  }
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int passes = IntArg(argc, argv, 1, 8);
  const int rounds = IntArg(argc, argv, 2, 3);
  const std::string only = TextArg(argc, argv, 3);
  MemorySessionStore store;
  CommitQueue queue(&store);
  SessionRegistry registry(&queue, 100000, nullptr);
  StarrefServiceImpl service(&registry, {}, nullptr);
  BareService bare;
  int port = 0, bare_port = 0;
  grpc::ServerBuilder b1, b2;
  b1.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  b1.RegisterService(&service);
  b2.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &bare_port);
  b2.RegisterService(&bare);
  auto server = b1.BuildAndStart();
  auto bare_server = b2.BuildAndStart();
  auto stub = v1::StarrefService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
  auto bare_stub = v1::StarrefService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(bare_port), grpc::InsecureChannelCredentials()));

  const SimulatedFlight flight = *SimulateFlight(LoadFlightConfig(passes), nullptr);
  const std::vector<v1::SampleBatch> batches = Batches(flight, 100);
  const size_t samples = Samples(batches);

  const auto drop = [&](const std::string& id) {
    grpc::ClientContext ctx;
    v1::DeleteSessionRequest req;
    req.set_session_id(id);
    v1::DeleteSessionResponse resp;
    (void)stub->DeleteSession(&ctx, req, &resp);
  };
  if (only == "starref" || only == "bare") {
    for (int r = 1; r <= rounds; ++r) {
      const std::string id = only == "bare" ? "" : NewSession(stub.get(), 10);
      const double s = Stream(only == "bare" ? bare_stub.get() : stub.get(), id, batches);
      std::printf("%s round %d: %.0f samples/s\n", only.c_str(), r, samples / s);
      if (!id.empty()) drop(id);
    }
    return 0;
  }
  // The session pipeline alone (check, store, apply), no gRPC: what the service adds per sample.
  {
    const std::string id = NewSession(stub.get(), 10);
    std::shared_ptr<FlightSession> session = *registry.Get(id);
    std::atomic<size_t> done{0};
    const double cpu0 = CpuSeconds();
    const auto before = ThreadCpuSeconds();
    const auto start = Clock::now();
    for (const v1::SampleBatch& b : batches) {
      const absl::Status s = session->Submit("", 0, b, false, [&](absl::StatusOr<BatchOutcome>) { ++done; });
      if (!s.ok()) std::fprintf(stderr, "Submit: %s\n", s.ToString().c_str());
    }
    queue.Flush();
    const double s = std::chrono::duration<double>(Clock::now() - start).count();
    const double cpu_s = CpuSeconds() - cpu0;
    std::printf(
        "session pipeline alone (Submit -> commit -> apply, memory store): %.0f samples/s  (CPU %.0f us a batch, %.2f "
        "cores busy)\n",
        Samples(batches) / s, 1e6 * cpu_s / static_cast<double>(batches.size()), cpu_s / s);
    PrintThreadCpu(before, ThreadCpuSeconds(), static_cast<double>(batches.size()));
  }
  // Rounds of the bare stream and starref's in turn: the ratio is taken within a round (this
  // machine's speed drifts between seconds) and its median over the rounds is the figure.
  const double n_batches = static_cast<double>(batches.size());
  std::printf("ingest at 100 samples a batch, one stream, %zu samples (%zu batches), %d rounds:\n", samples,
              batches.size(), rounds);
  std::vector<double> one_stream;
  for (int r = 1; r <= rounds; ++r) {
    // CPU time over wall time says whether the two cores were busy (client and server together).
    double cpu = CpuSeconds();
    auto threads = ThreadCpuSeconds();
    const double bare_s = Stream(bare_stub.get(), "", batches);
    const double bare_cpu = CpuSeconds() - cpu;
    const auto bare_threads = ThreadCpuSeconds();
    const std::string id = NewSession(stub.get(), 10);
    cpu = CpuSeconds();
    const auto starref_threads = ThreadCpuSeconds();
    const double starref_s = Stream(stub.get(), id, batches);
    const double starref_cpu = CpuSeconds() - cpu;
    one_stream.push_back(bare_s / starref_s);
    std::printf(" round %d\n  bare gRPC stream (ceiling): %10.0f samples/s  (CPU %.0f us a batch, %.2f cores busy)\n",
                r, samples / bare_s, 1e6 * bare_cpu / n_batches, bare_cpu / bare_s);
    PrintThreadCpu(threads, bare_threads, n_batches);
    std::printf(
        "  starref StreamSamples:      %10.0f samples/s  = %.0f%% of the ceiling  (CPU %.0f us a batch, %.2f cores "
        "busy)\n",
        samples / starref_s, 100.0 * bare_s / starref_s, 1e6 * starref_cpu / n_batches, starref_cpu / starref_s);
    PrintThreadCpu(starref_threads, ThreadCpuSeconds(), n_batches);
    drop(id);
  }

  // Eight streams at once, each on its own channel and (for starref) its own session.
  constexpr int kStreams = 8;
  const auto parallel = [&](bool bare_target) {
    std::vector<std::thread> threads;
    std::mutex ids_mu;
    std::vector<std::string> ids;
    const auto start = Clock::now();
    for (int s = 0; s < kStreams; ++s) {
      threads.emplace_back([&, bare_target] {
        auto channel = grpc::CreateCustomChannel(
            "127.0.0.1:" + std::to_string(bare_target ? bare_port : port), grpc::InsecureChannelCredentials(), [] {
              grpc::ChannelArguments a;
              a.SetInt("grpc.use_local_subchannel_pool", 1);  // a connection of its own
              return a;
            }());
        auto own = v1::StarrefService::NewStub(channel);
        const std::string id = bare_target ? "" : NewSession(own.get(), 10);
        Stream(own.get(), id, batches);
        std::lock_guard<std::mutex> lock(ids_mu);
        ids.push_back(id);
      });
    }
    for (std::thread& t : threads) t.join();
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (!bare_target) {
      for (const std::string& id : ids) drop(id);
    }
    return seconds;
  };
  std::printf("ingest over %d streams at once (own connections, own sessions), %d rounds:\n", kStreams, rounds);
  std::vector<double> eight_streams;
  for (int r = 1; r <= rounds; ++r) {
    const double bare_parallel = parallel(true);
    const double starref_parallel = parallel(false);
    eight_streams.push_back(bare_parallel / starref_parallel);
    std::printf(" round %d: bare %10.0f samples/s, starref %10.0f samples/s = %.0f%% of the ceiling\n", r,
                kStreams * samples / bare_parallel, kStreams * samples / starref_parallel,
                100.0 * bare_parallel / starref_parallel);
  }
  std::printf("starref / bare ceiling, median of %d rounds: one stream %.0f%% (target >= 50%%), 8 streams %.0f%%\n",
              rounds, 100 * Median(one_stream), 100 * Median(eight_streams));

  // Latency: 25 Hz IHDST + 200 Hz INS = 1 + 8 samples a batch, one batch in flight at a time.
  std::vector<v1::SampleBatch> small = Batches(flight, 9);
  small.resize(std::min<size_t>(small.size(), 7500));  // the first 300 s
  const std::vector<double> latency_us = LatenciesUs(stub.get(), small, 1, Latency::kEstimate);
  if (!latency_us.empty()) {
    std::printf(
        "batch -> running estimate latency over %zu batches (1 IHDST + 8 INS each): p50 %.0f us, p99 %.0f us (target "
        "p99 <= 5 ms)\n",
        latency_us.size(), Percentile(latency_us, 0.5), Percentile(latency_us, 0.99));
  }
  server->Shutdown();
  bare_server->Shutdown();
  return 0;
}
