// secure_ingest — what TLS and bearer tokens cost: the real service on loopback in one
// process, twice in the same run — plaintext without tokens (the baseline) and TLS with a token
// checked on every call — over the memory store.
//
//   secure_ingest CERT KEY CA [PASSES] [ROUNDS]   (scripts/bench makes the certificates)
//
// For each: samples/s at 100 samples a batch on one stream (median of ROUNDS interleaved rounds)
// and its ratio to plaintext, and the latency from sending a batch to its acknowledgement with
// one batch in flight (p50/p99).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "bench/load_common.h"
#include "formats/file_util.h"
#include "grpcpp/grpcpp.h"
#include "server/access.h"
#include "server/commit_queue.h"
#include "server/memory_store.h"
#include "server/service.h"
#include "server/session_registry.h"

namespace starref {
namespace {

constexpr char kToken[] = "bench-token-0123456789";

struct Target {
  std::string name;
  MemorySessionStore store;
  std::unique_ptr<CommitQueue> queue;
  std::unique_ptr<SessionRegistry> registry;
  std::unique_ptr<Authenticator> auth;
  std::unique_ptr<StarrefServiceImpl> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<v1::StarrefService::Stub> stub;
  std::vector<double> rates;
  double ack_p50_us = 0, ack_p99_us = 0;
};

// Every call's context: the token, when the target wants one.
PrepareCall Authorize(const Target& t) {
  if (!t.auth) return {};
  return [](grpc::ClientContext& ctx) { ctx.AddMetadata("authorization", std::string("Bearer ") + kToken); };
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  if (argc < 4) {
    std::fprintf(stderr, "usage: secure_ingest CERT KEY CA [PASSES] [ROUNDS]\n");
    return 2;
  }
  const int passes = IntArg(argc, argv, 4, 4);
  const int rounds = IntArg(argc, argv, 5, 3);
  const absl::StatusOr<std::string> cert = ReadFileToString(argv[1]), key = ReadFileToString(argv[2]),
                                    ca = ReadFileToString(argv[3]);
  if (!cert.ok() || !key.ok() || !ca.ok()) {
    std::fprintf(stderr, "cannot read the certificates\n");
    return 1;
  }
  const std::filesystem::path tokens =
      std::filesystem::temp_directory_path() / ("starref-bench-tokens-" + std::to_string(::getpid()));
  std::ofstream(tokens) << "bench writer " << Sha256Hex(kToken) << "\n";

  std::vector<std::unique_ptr<Target>> targets;
  for (const bool secure : {false, true}) {
    auto t = std::make_unique<Target>();
    t->name = secure ? "TLS + bearer token" : "plaintext, no token (baseline)";
    t->queue = std::make_unique<CommitQueue>(&t->store);
    t->registry = std::make_unique<SessionRegistry>(t->queue.get(), 100000, nullptr);
    if (secure) t->auth = std::move(*Authenticator::Create(tokens.string()));
    t->service = std::make_unique<StarrefServiceImpl>(t->registry.get(), ServiceLimits{}, nullptr, t->auth.get());
    std::shared_ptr<grpc::ServerCredentials> server_creds = grpc::InsecureServerCredentials();
    std::shared_ptr<grpc::ChannelCredentials> channel_creds = grpc::InsecureChannelCredentials();
    if (secure) {
      grpc::SslServerCredentialsOptions options;
      options.pem_key_cert_pairs.push_back({*key, *cert});
      server_creds = grpc::SslServerCredentials(options);
      channel_creds = grpc::SslCredentials({.pem_root_certs = *ca});
    }
    int port = 0;
    grpc::ServerBuilder b;
    b.AddListeningPort("127.0.0.1:0", server_creds, &port);
    b.RegisterService(t->service.get());
    t->server = b.BuildAndStart();
    t->stub = v1::StarrefService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), channel_creds));
    targets.push_back(std::move(t));
  }
  std::filesystem::remove(tokens);

  const IngestLoad load = MakeIngestLoad(passes);
  const std::vector<v1::SampleBatch>& batches = load.batches;
  const std::vector<v1::SampleBatch>& small = load.small;
  const double samples = load.samples;
  for (int r = 0; r < rounds; ++r) {
    for (auto& t : targets) {
      const PrepareCall prepare = Authorize(*t);
      t->rates.push_back(samples / Stream(t->stub.get(), NewSession(t->stub.get(), 10, prepare), batches, prepare));
    }
  }
  for (auto& t : targets) std::tie(t->ack_p50_us, t->ack_p99_us) = AckLatencyUs(t->stub.get(), small, Authorize(*t));
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const double base = median(targets[0]->rates);
  std::printf("ingest at 100 samples a batch, one stream, %.0f samples, median of %d rounds:\n", samples, rounds);
  for (auto& t : targets) {
    std::printf("  %-32s %10.0f samples/s = %3.0f%%   batch->ack p50 %4.0f us, p99 %5.0f us\n", t->name.c_str(),
                median(t->rates), 100 * median(t->rates) / base, t->ack_p50_us, t->ack_p99_us);
  }
  for (auto& t : targets) t->server->Shutdown();
  return 0;
}
