// session_soak — many live sessions at once: N ground stations each stream a flight in
// real time (25 Hz IHDST + 100 Hz INS, a batch every 200 ms) into its own session on loopback,
// for D seconds. Reports errors, the update latency (batch sent → the running estimate that
// includes it) p50/p99, and the server's memory per session.
//
//   session_soak [SESSIONS] [SECONDS]   (defaults 500 and 20)
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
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

namespace starref {
namespace {}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int sessions = IntArg(argc, argv, 1, 500);
  const double seconds = DoubleArg(argc, argv, 2, 20, 1);
  SimulationConfig c = PaperExperiment(1, 2);
  c.duration_s = seconds + 2;
  const SimulatedFlight flight = *SimulateFlight(c, nullptr);
  // 200 ms batches: 5 IHDST + 20 INS.
  std::vector<v1::SampleBatch> batches;
  size_t i = 0, k = 0;
  for (double t = 0.2; t <= seconds + 1e-9; t += 0.2) {
    v1::SampleBatch b;
    b.set_sequence(batches.size() + 1);
    const int64_t end = c.start.ns + static_cast<int64_t>(t * 1e9);
    while (k < flight.ins.size() && flight.ins[k].t.ns < end)
      (void)InsToProto(flight.ins[k++], TimeScale::kTai, b.mutable_ins());
    while (i < flight.ihdst.size() && flight.ihdst[i].t.ns < end)
      (void)IhdstToProto(flight.ihdst[i++], TimeScale::kTai, b.mutable_ihdst());
    batches.push_back(std::move(b));
  }

  MemorySessionStore store;
  CommitQueue queue(&store);
  SessionRegistry registry(&queue, sessions + 10, nullptr);
  StarrefServiceImpl service(&registry, {}, nullptr);
  int port = 0;
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const long rss_before = RssKb();

  std::atomic<int> errors{0};
  std::mutex mu;
  std::vector<double> latency_ms;
  std::vector<std::thread> stations;
  const auto start = Clock::now() + std::chrono::milliseconds(500);
  for (int s = 0; s < sessions; ++s) {
    stations.emplace_back([&, s] {
      auto stub = v1::StarrefService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      grpc::ClientContext create_ctx;
      v1::CreateSessionRequest create;
      create.mutable_config()->set_time_scale(v1::TIME_SCALE_TAI);
      create.mutable_config()->mutable_earth_orientation()->set_dut1_s(0);
      create.mutable_config()->set_flight_id("station-" + std::to_string(s));
      v1::CreateSessionResponse created;
      if (!stub->CreateSession(&create_ctx, create, &created).ok()) {
        ++errors;
        return;
      }
      grpc::ClientContext ctx;
      auto stream = stub->StreamSamples(&ctx);
      v1::StreamSamplesRequest req;
      req.mutable_open()->set_session_id(created.session().session_id());
      stream->Write(req);
      std::vector<Clock::time_point> sent(batches.size() + 2);
      std::mutex sent_mu;
      std::thread reader([&] {
        v1::StreamSamplesResponse r;
        std::vector<double> mine;
        while (stream->Read(&r)) {
          if (!r.has_estimate()) continue;
          std::lock_guard<std::mutex> lock(sent_mu);
          mine.push_back(
              std::chrono::duration<double, std::milli>(Clock::now() - sent[r.estimate().highest_sequence()]).count());
        }
        std::lock_guard<std::mutex> lock(mu);
        latency_ms.insert(latency_ms.end(), mine.begin(), mine.end());
      });
      // Stations start spread over the first 200 ms, then send a batch every 200 ms.
      const auto first = start + std::chrono::microseconds(200000LL * s / sessions);
      for (size_t b = 0; b < batches.size(); ++b) {
        std::this_thread::sleep_until(first + std::chrono::milliseconds(200 * static_cast<int64_t>(b)));
        *req.mutable_batch() = batches[b];
        {
          std::lock_guard<std::mutex> lock(sent_mu);
          sent[batches[b].sequence()] = Clock::now();
        }
        if (!stream->Write(req)) break;
      }
      stream->WritesDone();
      reader.join();
      if (!stream->Finish().ok()) ++errors;
    });
  }
  for (std::thread& t : stations) t.join();
  const long rss_after = RssKb();
  std::sort(latency_ms.begin(), latency_ms.end());
  const auto pct = [&](double p) {
    return latency_ms.empty() ? 0.0 : latency_ms[static_cast<size_t>(p * (latency_ms.size() - 1))];
  };
  std::printf("%d live sessions for %.0f s (25 Hz IHDST + 100 Hz INS each, a batch every 200 ms): %d errors\n",
              sessions, seconds, errors.load());
  std::printf("update latency over %zu running estimates: p50 %.2f ms, p99 %.2f ms (target p99 <= 50 ms)\n",
              latency_ms.size(), pct(0.5), pct(0.99));
  std::printf(
      "process memory: %.1f MiB before, %.1f MiB after = %.0f KiB per session (server and clients in one process)\n",
      rss_before / 1024.0, rss_after / 1024.0, static_cast<double>(rss_after - rss_before) / sessions);
  server->Shutdown();
  return errors.load() == 0 ? 0 : 1;
}
