// The service on an in-process channel: the translation and session plumbing give the core's own
// numbers, batches are atomic, and statuses are precise. (tests/service_test.py covers the real
// server process on loopback.)
#include <future>
#include <memory>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/sim.h"
#include "core/status_macros.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/memory_store.h"
#include "server/service.h"
#include "server/session_registry.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;

// The fixture's 2-minute paper flight: σ_τ of some tens of µs at its turn rates, so 0.2 ms is
// several σ and a twentieth of the 4 ms offset.
constexpr double kTimeOffsetToleranceS = 2e-4;

MATCHER(GrpcOk, "is OK") {
  *result_listener << arg.error_message();
  return arg.ok();
}

class InProcessService : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    stub_ = v1::StarrefService::NewStub(server_->InProcessChannel(grpc::ChannelArguments()));
    config_ = PaperExperiment(1, 77);
    config_.duration_s = 120;
    config_.ins_time_offset_s = 0.004;
    flight_ = *SimulateFlight(config_, nullptr);
  }
  void TearDown() override { server_->Shutdown(); }

  std::string Create(v1::SessionConfig config) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    *req.mutable_config() = config;
    v1::CreateSessionResponse resp;
    EXPECT_THAT(stub_->CreateSession(&ctx, req, &resp), GrpcOk());
    return resp.session().session_id();
  }

  std::vector<v1::SampleBatch> Batches(size_t per_batch) const {
    std::vector<v1::SampleBatch> out;
    size_t i = 0, k = 0;
    while (i < flight_.ihdst.size() || k < flight_.ins.size()) {
      v1::SampleBatch b;
      b.set_sequence(out.size() + 1);
      for (size_t n = 0; n < per_batch && (i < flight_.ihdst.size() || k < flight_.ins.size()); ++n) {
        if (k < flight_.ins.size() && (i == flight_.ihdst.size() || flight_.ins[k].t <= flight_.ihdst[i].t)) {
          EXPECT_THAT(InsToProto(flight_.ins[k++], TimeScale::kTai, b.mutable_ins()), IsOk());
        } else {
          EXPECT_THAT(IhdstToProto(flight_.ihdst[i++], TimeScale::kTai, b.mutable_ihdst()), IsOk());
        }
      }
      out.push_back(std::move(b));
    }
    return out;
  }

  grpc::Status Stream(const std::string& id, const std::vector<v1::SampleBatch>& batches,
                      std::vector<v1::StreamSamplesResponse>* responses) {
    grpc::ClientContext ctx;
    auto stream = stub_->StreamSamples(&ctx);
    // Read while writing: the server stops reading a client that does not read its responses.
    std::thread reader([&] {
      v1::StreamSamplesResponse r;
      while (stream->Read(&r)) responses->push_back(r);
    });
    v1::StreamSamplesRequest req;
    req.mutable_open()->set_session_id(id);
    stream->Write(req);
    for (const v1::SampleBatch& b : batches) {
      *req.mutable_batch() = b;
      if (!stream->Write(req)) break;
    }
    stream->WritesDone();
    reader.join();
    return stream->Finish();
  }

  v1::SessionConfig TaiConfig() const {
    v1::SessionConfig c;
    c.set_time_scale(v1::TIME_SCALE_TAI);
    c.mutable_earth_orientation()->set_dut1_s(0);
    c.mutable_earth_orientation()->set_xp_arcsec(0);
    c.mutable_earth_orientation()->set_yp_arcsec(0);
    c.mutable_estimator()->set_estimate_time_offset(true);
    return c;
  }

  MemorySessionStore store_;
  CommitQueue queue_{&store_};
  SessionRegistry registry_{&queue_, 10, nullptr};
  StarrefServiceImpl service_{&registry_, {.max_batch_samples = 1000}, nullptr};
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::StarrefService::Stub> stub_;
  SimulationConfig config_;
  SimulatedFlight flight_;
};

TEST_F(InProcessService, FinalSummaryIsTheCoresAssessmentOfTheSameSamples) {
  const std::string id = Create(TaiConfig());
  std::vector<v1::StreamSamplesResponse> responses;
  ASSERT_THAT(Stream(id, Batches(100), &responses), GrpcOk());
  grpc::ClientContext ctx;
  v1::FinalizeSessionRequest req;
  req.set_session_id(id);
  v1::FinalizeSessionResponse resp;
  ASSERT_THAT(stub_->FinalizeSession(&ctx, req, &resp), GrpcOk());

  // The core directly, on the samples as the translation reads them from the same batches (it
  // normalises quaternions, which moves their last bits), with the same options.
  std::vector<IhdstSample> ihdst;
  std::vector<InsSample> ins;
  for (const v1::SampleBatch& b : Batches(100)) {
    absl::StatusOr<std::vector<IhdstSample>> i = IhdstFromProto(b.ihdst(), TimeScale::kTai, "ihdst", nullptr);
    absl::StatusOr<std::vector<InsSample>> n = InsFromProto(b.ins(), TimeScale::kTai, "ins", nullptr);
    ASSERT_TRUE(i.ok() && n.ok());
    ihdst.insert(ihdst.end(), i->begin(), i->end());
    ins.insert(ins.end(), n->begin(), n->end());
  }
  AssessmentOptions options;
  options.estimator.estimate_time_offset = true;
  const EarthOrientationProvider eop(nullptr, {.ut1_minus_utc_s = 0.0, .xp_arcsec = 0.0, .yp_arcsec = 0.0});
  const AssessmentResult direct = *AssessFlight(options, eop, [&](FlightAssessment& pass) {
    for (const InsSample& s : ins) RETURN_IF_ERROR(pass.AddIns(s));        // all INS first: the order
    for (const IhdstSample& s : ihdst) RETURN_IF_ERROR(pass.AddIhdst(s));  // of arrival is free
    return absl::OkStatus();
  });
  const v1::AssessmentSummary expected = SummaryToProto(direct);
  EXPECT_EQ(resp.summary().epochs().paired(), expected.epochs().paired());
  EXPECT_EQ(resp.summary().installation_error_deg().yaw(), expected.installation_error_deg().yaw());
  EXPECT_EQ(resp.summary().misalignment_error_deg().roll(), expected.misalignment_error_deg().roll());
  EXPECT_EQ(resp.summary().time_offset_s(), expected.time_offset_s());
  EXPECT_NEAR(resp.summary().time_offset_s(), 0.004, kTimeOffsetToleranceS);
  EXPECT_EQ(resp.summary().session_id(), id);
  // Every batch was acknowledged, in order, and running estimates came along.
  uint64_t last_ack = 0;
  int estimates = 0;
  for (const auto& r : responses) {
    if (r.has_ack()) {
      EXPECT_GE(r.ack().highest_sequence(), last_ack);
      last_ack = r.ack().highest_sequence();
    }
    estimates += r.has_estimate();
  }
  EXPECT_EQ(last_ack, Batches(100).size());
  EXPECT_GT(estimates, 10);
}

TEST_F(InProcessService, AcksAreHeldBackOnlyWhileBatchesWait) {
  const std::vector<v1::SampleBatch> batches = Batches(50);
  // All at once: acks only rise, and the last names the last batch, however many were held back.
  std::vector<v1::StreamSamplesResponse> responses;
  ASSERT_THAT(Stream(Create(TaiConfig()), batches, &responses), GrpcOk());
  uint64_t last = 0;
  size_t acks = 0;
  for (const v1::StreamSamplesResponse& r : responses) {
    if (!r.has_ack()) continue;
    EXPECT_GE(r.ack().highest_sequence(), last);
    last = r.ack().highest_sequence();
    ++acks;
  }
  EXPECT_EQ(last, batches.size());
  std::printf("%zu batches at once: %zu acks\n", batches.size(), acks);
  // One at a time, as a live ground station sends: each batch is acknowledged by itself.
  grpc::ClientContext ctx;
  auto stream = stub_->StreamSamples(&ctx);
  v1::StreamSamplesRequest req;
  req.mutable_open()->set_session_id(Create(TaiConfig()));
  ASSERT_TRUE(stream->Write(req));
  v1::StreamSamplesResponse r;
  ASSERT_TRUE(stream->Read(&r));  // the open's ack
  for (size_t i = 0; i < 200; ++i) {
    *req.mutable_batch() = batches[i];
    ASSERT_TRUE(stream->Write(req));
    do {
      ASSERT_TRUE(stream->Read(&r));
    } while (!r.has_ack());
    EXPECT_EQ(r.ack().highest_sequence(), i + 1);
  }
  stream->WritesDone();
  while (stream->Read(&r)) {
  }
  EXPECT_THAT(stream->Finish(), GrpcOk());
}

TEST_F(InProcessService, ABadBatchLeavesTheSessionAsItWasAndNamesTheSample) {
  const std::string id = Create(TaiConfig());
  std::vector<v1::SampleBatch> batches = Batches(100);
  std::vector<v1::StreamSamplesResponse> responses;
  ASSERT_THAT(Stream(id, {batches[0], batches[1]}, &responses), GrpcOk());
  const v1::Session before = (*registry_.Get(id))->Describe();
  v1::SampleBatch bad = batches[2];
  bad.mutable_ins()->set_lat_deg(3, 91);
  responses.clear();
  const grpc::Status status = Stream(id, {bad}, &responses);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("batch.ins[3].lat_deg = 91"), std::string::npos) << status.error_message();
  const v1::Session after = (*registry_.Get(id))->Describe();
  EXPECT_EQ(after.ins_samples(), before.ins_samples());
  EXPECT_EQ(after.epochs().paired(), before.epochs().paired());
  EXPECT_EQ((*registry_.Get(id))->Attach("").highest_sequence, 2u);
  // The good batch then goes in.
  responses.clear();
  EXPECT_THAT(Stream(id, {batches[2]}, &responses), GrpcOk());
  EXPECT_EQ((*registry_.Get(id))->Attach("").highest_sequence, 3u);
}

// Submit, then wait for the commit queue to apply it.
absl::StatusOr<BatchOutcome> SubmitAndWait(FlightSession& session, const v1::SampleBatch& batch) {
  std::promise<absl::StatusOr<BatchOutcome>> promise;
  const absl::Status submitted =
      session.Submit("", session.Attach("").generation, batch, false,
                     [&](absl::StatusOr<BatchOutcome> o) { promise.set_value(std::move(o)); });
  if (!submitted.ok()) return submitted;
  return promise.get_future().get();
}

TEST_F(InProcessService, ASessionHoldsAtMostItsLimitOfSamples) {
  MemorySessionStore store;
  CommitQueue queue(&store);
  ASSERT_THAT(queue.CommitAndWait({.kind = StoreWrite::Kind::kCreateSession, .session_id = "small"}), IsOk());
  auto session = *FlightSession::Create("small", TaiConfig(), nullptr, &queue, /*max_samples=*/250);
  const std::vector<v1::SampleBatch> batches = Batches(100);
  EXPECT_THAT(SubmitAndWait(*session, batches[0]), IsOk());
  EXPECT_THAT(SubmitAndWait(*session, batches[1]), IsOk());
  const absl::StatusOr<BatchOutcome> third = SubmitAndWait(*session, batches[2]);
  EXPECT_EQ(third.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(third.status().message().find("limit of 250"), absl::string_view::npos);
  EXPECT_EQ(session->Attach("").highest_sequence, 2u);
  EXPECT_EQ(session->Describe().ins_samples() + session->Describe().ihdst_samples(), 200u);
}

TEST_F(InProcessService, ASequenceGapIsRefusedAndAnAckOfNMeansBatchesOneToN) {
  MemorySessionStore store;
  CommitQueue queue(&store);
  ASSERT_THAT(queue.CommitAndWait({.kind = StoreWrite::Kind::kCreateSession, .session_id = "gaps"}), IsOk());
  auto session = *FlightSession::Create("gaps", TaiConfig(), nullptr, &queue);
  const std::vector<v1::SampleBatch> batches = Batches(100);
  const auto held = [&](size_t n) {
    size_t samples = 0;
    for (size_t i = 0; i < n; ++i) samples += batches[i].ihdst().time_ns_size() + batches[i].ins().time_ns_size();
    return samples;
  };
  // The order of the report: 1, 2, 2, 1 are acknowledged 1, 2, 2, 2; then 5 (3 never sent) and
  // 4 are refused, naming the sequence expected.
  std::vector<uint64_t> acks;
  for (size_t seq : {1, 2, 2, 1}) {
    absl::StatusOr<BatchOutcome> o = SubmitAndWait(*session, batches[seq - 1]);
    ASSERT_THAT(o, IsOk());
    acks.push_back(o->highest_sequence);
    EXPECT_EQ(session->Describe().ihdst_samples() + session->Describe().ins_samples(), held(o->highest_sequence));
  }
  EXPECT_EQ(acks, (std::vector<uint64_t>{1, 2, 2, 2}));
  for (size_t seq : {5, 4}) {
    const absl::StatusOr<BatchOutcome> o = SubmitAndWait(*session, batches[seq - 1]);
    EXPECT_EQ(o.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_NE(o.status().message().find(absl::StrCat("batch.sequence = ", seq, ", expected 3")),
              absl::string_view::npos)
        << o.status();
  }
  EXPECT_EQ(session->Attach("").highest_sequence, 2u);
  EXPECT_EQ(session->Describe().ihdst_samples() + session->Describe().ins_samples(), held(2));
  // Each stream numbers its own batches.
  v1::SampleBatch other = batches[2];
  other.set_sequence(1);
  std::promise<absl::StatusOr<BatchOutcome>> done;
  ASSERT_TRUE(session
                  ->Submit("ins", session->Attach("ins").generation, other, false,
                           [&](absl::StatusOr<BatchOutcome> o) { done.set_value(std::move(o)); })
                  .ok());
  EXPECT_EQ(done.get_future().get()->highest_sequence, 1u);
  EXPECT_EQ(session->Attach("").highest_sequence, 2u);
}

TEST_F(InProcessService, ACreateWithARequestIdMakesOneSessionHoweverOftenItComes) {
  v1::SessionConfig config = TaiConfig();
  config.set_owner("alice");
  std::vector<std::string> ids(6);
  std::vector<std::thread> threads;
  for (std::string& id : ids) {
    threads.emplace_back([&] { id = (*registry_.Create(config, 0, "one-request"))->id(); });
  }
  for (std::thread& t : threads) t.join();
  for (const std::string& id : ids) EXPECT_EQ(id, ids[0]);
  EXPECT_EQ(registry_.List("", 100)->size(), 1u);
  // Another principal's request of the same id is another request.
  v1::SessionConfig bob = config;
  bob.set_owner("bob");
  EXPECT_NE((*registry_.Create(bob, 0, "one-request"))->id(), ids[0]);
  // The same id for another configuration is refused, naming the session it made.
  v1::SessionConfig changed = config;
  changed.set_flight_id("another");
  const absl::StatusOr<std::shared_ptr<FlightSession>> refused = registry_.Create(changed, 0, "one-request");
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(refused.status().message().find(ids[0]), absl::string_view::npos) << refused.status();
  // At the registry's limit a retry still finds its session.
  for (int i = 0; i < 8; ++i) ASSERT_THAT(registry_.Create(config), IsOk());
  EXPECT_EQ(registry_.Create(config).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ((*registry_.Create(config, 0, "one-request"))->id(), ids[0]);
}

TEST_F(InProcessService, TheReferencesOfABatchFitADefaultClient) {
  MemorySessionStore store;
  CommitQueue queue(&store);
  ASSERT_THAT(queue.CommitAndWait({.kind = StoreWrite::Kind::kCreateSession, .session_id = "refs"}), IsOk());
  auto session = *FlightSession::Create("refs", TaiConfig(), nullptr, &queue);
  // The whole 120 s flight (3,000 IHDST epochs) in one batch: one part, every epoch in it. The
  // split into several parts is tested at 100,000 epochs by tests/api_contract_test.py.
  v1::SampleBatch all;
  all.set_sequence(1);
  for (const v1::SampleBatch& b : Batches(100)) {
    all.mutable_ihdst()->MergeFrom(b.ihdst());
    all.mutable_ins()->MergeFrom(b.ins());
  }
  std::promise<absl::StatusOr<BatchOutcome>> done;
  ASSERT_TRUE(session
                  ->Submit("", session->Attach("").generation, all, true,
                           [&](absl::StatusOr<BatchOutcome> o) { done.set_value(std::move(o)); })
                  .ok());
  const absl::StatusOr<BatchOutcome> outcome = done.get_future().get();
  ASSERT_THAT(outcome, IsOk());
  ASSERT_EQ(outcome->references.size(), 1u);
  EXPECT_EQ(outcome->references[0].time_ns_size(), static_cast<int>(session->Describe().epochs().paired()));
  EXPECT_LT(outcome->references[0].ByteSizeLong(), kMaxResponseBytes);
}

TEST_F(InProcessService, EarthOrientationMissingWithinABatchNamesTheFirstSampleWithoutIt) {
  // The session's own table ends a day or two after the flight starts, and a batch's IHDST
  // samples, 4 h apart, run past its end: the error must name the first sample the table does
  // not cover, as Earth orientation taken sample by sample says, not the batch's last.
  const TaiTime t0 = flight_.ihdst.front().t;
  const int64_t day = kMjdTaiEpoch + t0.ns / kNanosPerDay;
  v1::SessionConfig config;
  config.set_time_scale(v1::TIME_SCALE_TAI);
  config.mutable_earth_orientation()->set_error_outside_table(true);
  for (int64_t mjd = day - 5; mjd <= day + 1; ++mjd) {
    v1::EopRow* row = config.mutable_earth_orientation()->add_rows();
    row->set_mjd(mjd);
    row->set_ut1_minus_utc_s(-0.1);
  }
  v1::SampleBatch batch;
  batch.set_sequence(1);
  std::vector<TaiTime> times;
  for (int k = 0; k < 20; ++k) {
    IhdstSample s = flight_.ihdst[k];
    s.t.ns = t0.ns + k * int64_t{4 * 3600} * 1'000'000'000;
    times.push_back(s.t);
    ASSERT_THAT(IhdstToProto(s, TimeScale::kTai, batch.mutable_ihdst()), IsOk());
  }
  absl::StatusOr<SessionEarthOrientation> eop = EarthOrientationFromProto(config.earth_orientation(), nullptr, "eop");
  ASSERT_THAT(eop, IsOk());
  const EarthOrientationProvider provider = eop->Provider();
  size_t first_missing = times.size();
  for (size_t k = 0; k < times.size() && first_missing == times.size(); ++k) {
    if (!provider.At(times[k], nullptr).ok()) first_missing = k;
  }
  ASSERT_GT(first_missing, 0u);
  ASSERT_LT(first_missing, times.size() - 1) << "the batch must straddle the table's end";
  std::vector<v1::StreamSamplesResponse> responses;
  const grpc::Status status = Stream(Create(config), {batch}, &responses);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::OUT_OF_RANGE) << status.error_message();
  EXPECT_NE(status.error_message().find(absl::StrCat("batch.ihdst[", first_missing, "]")), std::string::npos)
      << status.error_message();
}

TEST_F(InProcessService, LimitsAndUnknownSessionsGetTheirCodes) {
  v1::SampleBatch big;
  big.set_sequence(1);
  for (int k = 0; k < 1001; ++k) {
    big.mutable_ins()->add_time_ns(k);
  }
  const std::string id = Create(TaiConfig());
  std::vector<v1::StreamSamplesResponse> responses;
  EXPECT_EQ(Stream(id, {big}, &responses).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(Stream("nope", {}, &responses).error_code(), grpc::StatusCode::NOT_FOUND);
  for (int i = 0; i < 9; ++i) Create(TaiConfig());  // the registry's limit is 10
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  v1::CreateSessionResponse resp;
  EXPECT_EQ(stub_->CreateSession(&ctx, req, &resp).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

}  // namespace
}  // namespace starref
