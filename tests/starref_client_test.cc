// Tests of client/starref_client against a server in this process on loopback: a call waits out
// a server that is not up yet, an answer is not retried, a sample stream rides through a server
// restart in mid-flight and resumes from the acknowledged sequence, and a second stream of the
// same batches adds nothing. Whether to retry is decided by the server's status codes, never by
// elapsed time, so nothing here depends on the wall clock beyond the retry window.
#include "client/starref_client.h"

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "core/sim.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "proto/translation.h"
#include "server/commit_queue.h"
#include "server/memory_store.h"
#include "server/service.h"
#include "server/session_registry.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;

// Long enough for a loaded machine to restart an in-process server; the tests end as soon as the
// call succeeds, so this bounds a failure, not a run.
const absl::Duration kRetryWindow = absl::Seconds(30);

// The sessions outlive the gRPC server and its service, as a store outlives a process.
class LoopbackServer {
 public:
  // Port 0: any free one.
  void Start(int port = 0) {
    service_ = std::make_unique<StarrefServiceImpl>(&registry_, ServiceLimits{.max_batch_samples = 1000}, nullptr);
    grpc::ServerBuilder builder;
    builder.AddListeningPort(absl::StrFormat("127.0.0.1:%d", port), grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_GT(port_, 0);
  }
  // As starref-server does on SIGTERM: open streams end with UNAVAILABLE once acknowledged.
  void Stop() {
    if (!server_) return;
    service_->Drain();
    (void)service_->WaitDrained(std::chrono::seconds(10));
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
    server_->Wait();
    server_.reset();
  }
  ~LoopbackServer() { Stop(); }
  int port() const { return port_; }
  std::string address() const { return absl::StrFormat("127.0.0.1:%d", port_); }

 private:
  MemorySessionStore store_;
  CommitQueue queue_{&store_};
  SessionRegistry registry_{&queue_, 10, nullptr};
  std::unique_ptr<StarrefServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

v1::SessionConfig TaiConfig() {
  v1::SessionConfig c;
  c.set_time_scale(v1::TIME_SCALE_TAI);
  c.mutable_earth_orientation()->set_dut1_s(0);
  c.mutable_earth_orientation()->set_xp_arcsec(0);
  c.mutable_earth_orientation()->set_yp_arcsec(0);
  return c;
}

// A 60 s flight (1500 IHDST epochs at 25 Hz, all bracketed by INS samples) in batches of 100
// samples, numbered from 1.
std::vector<v1::SampleBatch> FlightBatches() {
  SimulationConfig c = PaperExperiment(1, 91);
  c.duration_s = 60;
  const SimulatedFlight f = *SimulateFlight(c, nullptr);
  std::vector<v1::SampleBatch> out;
  size_t i = 0, k = 0;
  while (i < f.ihdst.size() || k < f.ins.size()) {
    v1::SampleBatch b;
    b.set_sequence(out.size() + 1);
    for (int n = 0; n < 100 && (i < f.ihdst.size() || k < f.ins.size()); ++n) {
      if (k < f.ins.size() && (i == f.ihdst.size() || f.ins[k].t <= f.ihdst[i].t)) {
        EXPECT_THAT(InsToProto(f.ins[k++], TimeScale::kTai, b.mutable_ins()), IsOk());
      } else {
        EXPECT_THAT(IhdstToProto(f.ihdst[i++], TimeScale::kTai, b.mutable_ihdst()), IsOk());
      }
    }
    out.push_back(std::move(b));
  }
  return out;
}
constexpr uint32_t kFlightEpochs = 1500;

// Hands out batches [from, to) of `batches`, calling `before(sequence)` before each.
StarrefClient::BatchSource Source(const std::vector<v1::SampleBatch>& batches, size_t from, size_t to,
                                  std::function<void(uint64_t)> before = nullptr) {
  auto next = std::make_shared<size_t>(from);
  return [&batches, next, to, before]() -> absl::StatusOr<std::optional<v1::SampleBatch>> {
    if (*next >= to) return std::optional<v1::SampleBatch>();
    if (before) before(batches[*next].sequence());
    return std::optional<v1::SampleBatch>(batches[(*next)++]);
  };
}

TEST(StarrefClient, WaitsOutAServerThatIsNotUpYet) {
  // A port that was free a moment ago, with nothing on it now.
  int port = 0;
  {
    LoopbackServer probe;
    probe.Start();
    port = probe.port();
  }
  LoopbackServer server;
  std::vector<absl::StatusCode> failures;
  ClientOptions options{.retry_for = kRetryWindow, .initial_backoff = absl::Milliseconds(20)};
  // The first refusal brings the server up: the retry must then reach it.
  options.on_retry = [&](absl::string_view, const absl::Status& failure, absl::Duration) {
    if (failures.empty()) server.Start(port);
    failures.push_back(failure.code());
  };
  StarrefClient client(absl::StrFormat("127.0.0.1:%d", port), options);
  const absl::StatusOr<v1::Session> session = client.CreateSession(TaiConfig());
  ASSERT_THAT(session, IsOk());
  EXPECT_FALSE(session->session_id().empty());
  ASSERT_FALSE(failures.empty());
  EXPECT_EQ(failures[0], absl::StatusCode::kUnavailable);
  // The session the retried call made is there, once.
  const absl::StatusOr<v1::Session> again = client.GetSession(session->session_id());
  ASSERT_THAT(again, IsOk());
  EXPECT_EQ(again->session_id(), session->session_id());
}

TEST(StarrefClient, WithoutARetryWindowAnOutageIsReturnedAtOnce) {
  int port = 0;
  {
    LoopbackServer probe;
    probe.Start();
    port = probe.port();
  }
  int retries = 0;
  ClientOptions options;
  options.on_retry = [&](absl::string_view, const absl::Status&, absl::Duration) { ++retries; };
  StarrefClient client(absl::StrFormat("127.0.0.1:%d", port), options);
  EXPECT_THAT(client.CreateSession(TaiConfig()), StatusIs(absl::StatusCode::kUnavailable, ::testing::_));
  EXPECT_EQ(retries, 0);
}

TEST(StarrefClient, AnAnswerIsNotRetried) {
  LoopbackServer server;
  server.Start();
  int retries = 0;
  ClientOptions options{.retry_for = kRetryWindow};
  options.on_retry = [&](absl::string_view, const absl::Status&, absl::Duration) { ++retries; };
  StarrefClient client(server.address(), options);
  EXPECT_THAT(client.GetSession("no-such-session"), StatusIs(absl::StatusCode::kNotFound, ::testing::_));
  EXPECT_EQ(retries, 0);
}

TEST(StarrefClient, AStreamResumesAcrossAServerRestartAndLosesNothing) {
  const std::vector<v1::SampleBatch> batches = FlightBatches();
  ASSERT_GT(batches.size(), 20u);
  LoopbackServer server;
  server.Start();
  const int port = server.port();
  std::vector<absl::StatusCode> failures;
  ClientOptions options{.retry_for = kRetryWindow, .initial_backoff = absl::Milliseconds(20)};
  options.on_retry = [&](absl::string_view, const absl::Status& failure, absl::Duration) {
    failures.push_back(failure.code());
  };
  StarrefClient client(server.address(), options);
  const absl::StatusOr<v1::Session> session = client.CreateSession(TaiConfig());
  ASSERT_THAT(session, IsOk());
  // Halfway through the flight the server goes down and comes back on the same port.
  const uint64_t restart_at = batches.size() / 2;
  bool restarted = false;
  const absl::Status streamed = client.StreamBatches(session->session_id(),
                                                     Source(batches, 0, batches.size(),
                                                            [&](uint64_t sequence) {
                                                              if (sequence != restart_at || restarted) return;
                                                              restarted = true;
                                                              server.Stop();
                                                              server.Start(port);
                                                            }),
                                                     nullptr);
  ASSERT_THAT(streamed, IsOk());
  EXPECT_TRUE(restarted);
  ASSERT_FALSE(failures.empty());  // the restart was noticed and ridden through
  EXPECT_EQ(failures[0], absl::StatusCode::kUnavailable);
  const absl::StatusOr<v1::AssessmentSummary> summary = client.FinalizeSession(session->session_id());
  ASSERT_THAT(summary, IsOk());
  // Every IHDST epoch of the flight, none lost at the restart and none twice.
  EXPECT_EQ(summary->epochs().paired(), kFlightEpochs);
  EXPECT_EQ(summary->epochs().unpaired(), 0u);
}

TEST(StarrefClient, StreamingTheSameBatchesAgainAddsNothing) {
  const std::vector<v1::SampleBatch> batches = FlightBatches();
  LoopbackServer server;
  server.Start();
  StarrefClient client(server.address(), ClientOptions{.retry_for = kRetryWindow});
  const absl::StatusOr<v1::Session> session = client.CreateSession(TaiConfig());
  ASSERT_THAT(session, IsOk());
  // A ground station that stopped after a third of the flight and starts again from its files.
  const size_t third = batches.size() / 3;
  ASSERT_THAT(client.StreamBatches(session->session_id(), Source(batches, 0, third), nullptr), IsOk());
  ASSERT_THAT(client.StreamBatches(session->session_id(), Source(batches, 0, batches.size()), nullptr), IsOk());
  const absl::StatusOr<v1::AssessmentSummary> summary = client.FinalizeSession(session->session_id());
  ASSERT_THAT(summary, IsOk());
  EXPECT_EQ(summary->epochs().paired(), kFlightEpochs);
  // Finalising again answers with the same summary.
  const absl::StatusOr<v1::AssessmentSummary> again = client.FinalizeSession(session->session_id());
  ASSERT_THAT(again, IsOk());
  EXPECT_EQ(again->epochs().paired(), kFlightEpochs);
}

TEST(RandomRequestId, IsAVersion4UuidAndDiffersEachTime) {
  const std::string a = RandomRequestId(), b = RandomRequestId();
  // 8-4-4-4-12 hex digits, version nibble 4, variant bits 10 (8, 9, a or b).
  ASSERT_EQ(a.size(), 36u);
  for (size_t i : {8u, 13u, 18u, 23u}) EXPECT_EQ(a[i], '-') << i;
  EXPECT_EQ(a[14], '4');
  EXPECT_NE(std::string("89ab").find(a[19]), std::string::npos) << a;
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace starref
