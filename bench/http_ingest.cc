// http_ingest — what the HTTP/JSON face and the metrics cost, against baselines measured in the
// same run, with the real service in one process over the memory store:
//   1. gRPC stream ingest with the metrics interceptor off (the baseline) and on;
//   2. HTTP JSON ingest, one POST …/batches a batch on one kept-alive connection, against the
//      bare HTTP ceiling: the same bodies posted to a cpp-httplib server whose handler does nothing;
//   3. WATCHERS server-sent-event watchers of one live session fed a batch every 20 ms: the delay
//      from a batch's acknowledgement to each watcher's event for it (p50, p99), and the process's
//      CPU while it runs (server and the watchers' client threads together).
//
//   http_ingest [PASSES] [ROUNDS] [WATCHERS]
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "bench/load_common.h"
#include "grpcpp/grpcpp.h"
#include "httplib.h"
#include "proto/translation.h"
#include "server/commit_queue.h"
#include "server/http_gateway.h"
#include "server/memory_store.h"
#include "server/metrics.h"
#include "server/service.h"
#include "server/session_registry.h"

namespace starref {
namespace {

struct Target {
  MemorySessionStore store;
  std::unique_ptr<CommitQueue> queue;
  std::unique_ptr<SessionRegistry> registry;
  std::unique_ptr<StarrefServiceImpl> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<v1::StarrefService::Stub> stub;
  std::unique_ptr<HttpGateway> http;
  int http_port = 0;
};

std::unique_ptr<Target> Start(Metrics* metrics, ServiceLimits limits, size_t watchers) {
  auto t = std::make_unique<Target>();
  t->queue = std::make_unique<CommitQueue>(&t->store);
  t->registry = std::make_unique<SessionRegistry>(t->queue.get(), 100000, nullptr);
  t->service = std::make_unique<StarrefServiceImpl>(t->registry.get(), limits, nullptr);
  int port = 0;
  grpc::ServerBuilder b;
  b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  b.RegisterService(t->service.get());
  if (metrics != nullptr) {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(metrics->GrpcInterceptorFactory());
    b.experimental().SetInterceptorCreators(std::move(interceptors));
  }
  t->server = b.BuildAndStart();
  t->stub = v1::StarrefService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
  HttpOptions o;
  o.listen = "127.0.0.1:0";
  o.max_watchers = watchers + 4;
  o.max_requests_per_principal = watchers + 16;
  t->http = std::make_unique<HttpGateway>(t->service.get(), nullptr, o, nullptr, metrics);
  t->http_port = t->http->Start().value_or(0);
  return t;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// The bodies of POST …/batches for `batches`.
std::vector<std::string> Bodies(const std::vector<v1::SampleBatch>& batches) {
  std::vector<std::string> bodies;
  for (const v1::SampleBatch& b : batches) {
    v1::AppendBatchRequest r;
    *r.mutable_batch() = b;
    bodies.push_back(MessageJson(r));
  }
  return bodies;
}

// Posts every body in turn on one connection; seconds, or a negative number on a failure.
double PostAll(int port, const std::string& path, const std::vector<std::string>& bodies) {
  httplib::Client client("127.0.0.1", port);
  client.set_keep_alive(true);
  client.set_tcp_nodelay(true);
  const Clock::time_point start = Clock::now();
  for (const std::string& body : bodies) {
    httplib::Result r = client.Post(path.c_str(), body, "application/json");
    if (!r || r->status != 200) {
      std::fprintf(stderr, "POST %s: %s\n", path.c_str(), r ? r->body.substr(0, 200).c_str() : "no answer");
      return -1;
    }
  }
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int passes = IntArg(argc, argv, 1, 2);
  const int rounds = IntArg(argc, argv, 2, 3);
  const int watchers = IntArg(argc, argv, 3, 100);
  const IngestLoad load = MakeIngestLoad(passes);

  // 1. gRPC stream ingest, metrics off and on, interleaved rounds.
  Metrics metrics;
  Metrics::Install(&metrics);
  std::unique_ptr<Target> plain = Start(nullptr, ServiceLimits{}, 0);
  std::unique_ptr<Target> counted = Start(&metrics, ServiceLimits{}, 0);
  std::vector<double> off, on;
  for (int r = 0; r < rounds; ++r) {
    Metrics::Install(nullptr);
    off.push_back(load.samples / Stream(plain->stub.get(), NewSession(plain->stub.get(), 10), load.batches));
    Metrics::Install(&metrics);
    on.push_back(load.samples / Stream(counted->stub.get(), NewSession(counted->stub.get(), 10), load.batches));
  }
  std::printf("gRPC stream ingest, 100 samples a batch, %.0f samples, median of %d rounds:\n", load.samples, rounds);
  std::printf("  metrics off (baseline)  %10.0f samples/s\n", Median(off));
  std::printf("  metrics on              %10.0f samples/s = %5.1f%%\n", Median(on), 100 * Median(on) / Median(off));

  // 2. HTTP JSON ingest against the bare HTTP ceiling, the same bodies.
  const std::vector<std::string> bodies = Bodies(load.batches);
  size_t body_bytes = 0;
  for (const std::string& b : bodies) body_bytes += b.size();
  // Two ceilings of the HTTP layer alone: a handler that does nothing, and one that parses the
  // body into the request message as the gateway does (the JSON's cost without the session's).
  httplib::Server bare;
  bare.set_tcp_nodelay(true);
  bare.Post("/v1/sessions/bare/batches",
            [](const httplib::Request&, httplib::Response& res) { res.set_content("{}", "application/json"); });
  bare.Post("/v1/sessions/parse/batches", [](const httplib::Request& req, httplib::Response& res) {
    v1::AppendBatchRequest r;
    res.status = ParseMessageJson(req.body, &r).ok() ? 200 : 400;
    res.set_content("{}", "application/json");
  });
  const int bare_port = bare.bind_to_any_port("127.0.0.1");
  std::thread bare_thread([&] { bare.listen_after_bind(); });
  std::vector<double> json_rates, bare_rates, parse_rates, grpc_rates;
  for (int r = 0; r < rounds; ++r) {
    const std::string session = NewSession(counted->stub.get(), 10);
    json_rates.push_back(load.samples / PostAll(counted->http_port, "/v1/sessions/" + session + "/batches", bodies));
    bare_rates.push_back(load.samples / PostAll(bare_port, "/v1/sessions/bare/batches", bodies));
    parse_rates.push_back(load.samples / PostAll(bare_port, "/v1/sessions/parse/batches", bodies));
    grpc_rates.push_back(load.samples / Stream(counted->stub.get(), NewSession(counted->stub.get(), 10), load.batches));
  }
  bare.stop();
  bare_thread.join();
  std::printf("HTTP JSON ingest, one POST a batch on one connection (%.1f MB of JSON), median of %d rounds:\n",
              body_bytes / 1e6, rounds);
  std::printf("  bare HTTP, a handler that does nothing     %10.0f samples/s\n", Median(bare_rates));
  std::printf("  bare HTTP ceiling, the handler parses JSON %10.0f samples/s\n", Median(parse_rates));
  std::printf(
      "  HTTP JSON, AppendBatch                     %10.0f samples/s = %5.1f%% of that ceiling, %5.1f%% of gRPC\n",
      Median(json_rates), 100 * Median(json_rates) / Median(parse_rates),
      100 * Median(json_rates) / Median(grpc_rates));
  std::printf("  gRPC stream (same run)                     %10.0f samples/s\n", Median(grpc_rates));

  // 3. Watchers of one live session.
  std::unique_ptr<Target> live = Start(&metrics, ServiceLimits{.max_watches_per_principal = 0}, watchers);
  const std::string session = NewSession(live->stub.get(), 1);
  std::mutex mu;
  // sequence → when it was sent: its acknowledgement comes after (the commit) and the
  // watchers' events after that, so send → event bounds ack → event from above.
  std::map<uint64_t, Clock::time_point> acked;
  std::vector<std::pair<uint64_t, Clock::time_point>> seen;  // (sequence, when a watcher had it)
  std::atomic<int> connected{0};
  std::vector<std::unique_ptr<httplib::Client>> clients;
  std::vector<std::thread> threads;
  for (int w = 0; w < watchers; ++w) {
    clients.push_back(std::make_unique<httplib::Client>("127.0.0.1", live->http_port));
    clients.back()->set_read_timeout(60, 0);
    threads.emplace_back([&, client = clients.back().get()] {
      std::string pending;
      bool counted_in = false;
      client->Get(("/v1/sessions/" + session + "/watch").c_str(), [&](const char* data, size_t n) {
        if (!counted_in) {
          counted_in = true;
          ++connected;
        }
        pending.append(data, n);
        for (size_t end; (end = pending.find("\n\n")) != std::string::npos; pending.erase(0, end + 2)) {
          const std::string event = pending.substr(0, end);
          const size_t key = event.find("\"highest_sequence\":\"");
          if (key == std::string::npos) continue;
          uint64_t seq = 0;
          const size_t from = key + 20;
          if (!absl::SimpleAtoi(event.substr(from, event.find('"', from) - from), &seq)) continue;
          std::lock_guard<std::mutex> lock(mu);
          seen.emplace_back(seq, Clock::now());
          if (event.find("\"final\":true") != std::string::npos) return false;
        }
        return true;
      });
    });
  }
  // A first batch so that each watcher has an event and is known to be connected.
  const std::vector<v1::SampleBatch>& feed = load.small;
  const auto append = [&](const v1::SampleBatch& b) {
    grpc::ClientContext ctx;
    v1::AppendBatchRequest req;
    req.set_session_id(session);
    *req.mutable_batch() = b;
    v1::AppendBatchResponse resp;
    {
      std::lock_guard<std::mutex> lock(mu);
      acked[b.sequence()] = Clock::now();
    }
    const grpc::Status s = live->stub->AppendBatch(&ctx, req, &resp);
    if (!s.ok()) std::fprintf(stderr, "AppendBatch: %s\n", s.error_message().c_str());
  };
  append(feed[0]);
  const Clock::time_point wait_until = Clock::now() + std::chrono::seconds(30);
  while (connected.load() < watchers && Clock::now() < wait_until)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const double cpu_before = CpuSeconds();
  const Clock::time_point fed_from = Clock::now();
  const size_t fed = std::min<size_t>(feed.size(), 500);
  for (size_t i = 1; i < fed; ++i) {
    append(feed[i]);
    std::this_thread::sleep_until(fed_from + std::chrono::milliseconds(20 * i));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double wall = std::chrono::duration<double>(Clock::now() - fed_from).count();
  const double cpu = CpuSeconds() - cpu_before;
  {
    grpc::ClientContext ctx;
    v1::FinalizeSessionRequest req;
    req.set_session_id(session);
    v1::FinalizeSessionResponse resp;
    (void)live->stub->FinalizeSession(&ctx, req, &resp);
  }
  for (std::thread& t : threads) t.join();
  std::vector<double> delays_ms;
  {
    std::lock_guard<std::mutex> lock(mu);
    for (const auto& [seq, when] : seen) {
      if (seq < 2) continue;  // the first event of each watcher is the latest at connection
      const auto a = acked.find(seq);
      if (a != acked.end()) delays_ms.push_back(std::chrono::duration<double>(when - a->second).count() * 1e3);
    }
  }
  std::sort(delays_ms.begin(), delays_ms.end());
  const auto pct = [&](double p) { return Percentile(delays_ms, p); };
  std::printf("%d SSE watchers of one session fed a batch every 20 ms (%zu batches, %d connected):\n", watchers, fed,
              connected.load());
  std::printf(
      "  batch sent -> event (an upper bound of ack -> event): p50 %.1f ms, p99 %.1f ms, max %.1f ms over %zu\n"
      "  events (newest only: a watcher that falls behind skips to the latest)\n",
      pct(0.5), pct(0.99), delays_ms.empty() ? 0.0 : delays_ms.back(), delays_ms.size());
  std::printf("  process CPU while fed: %.2f cores (server and the watchers' client threads together)\n", cpu / wall);
  live->http->Stop();
  counted->http->Stop();
  plain->http->Stop();
  Metrics::Install(nullptr);
  for (auto* t : {plain.get(), counted.get(), live.get()}) t->server->Shutdown();
  return 0;
}
