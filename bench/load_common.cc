#include "bench/load_common.h"

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <thread>

#include "grpcpp/grpcpp.h"
#include "proto/translation.h"

namespace starref {

std::vector<v1::SampleBatch> Batches(const SimulatedFlight& f, size_t per_batch) {
  std::vector<v1::SampleBatch> out;
  uint64_t seq = 0;
  for (const FlightBatch& cut : CutIntoBatches(f, per_batch)) {
    v1::SampleBatch b;
    b.set_sequence(++seq);
    for (const IhdstSample& s : cut.ihdst) (void)IhdstToProto(s, TimeScale::kTai, b.mutable_ihdst());
    for (const InsSample& s : cut.ins) (void)InsToProto(s, TimeScale::kTai, b.mutable_ins());
    out.push_back(std::move(b));
  }
  return out;
}

double Stream(v1::StarrefService::Stub* stub, const std::string& session, const std::vector<v1::SampleBatch>& batches,
              const PrepareCall& prepare) {
  grpc::ClientContext ctx;
  if (prepare) prepare(ctx);
  auto stream = stub->StreamSamples(&ctx);
  v1::StreamSamplesRequest open;
  open.mutable_open()->set_session_id(session);
  stream->Write(open);
  const auto start = Clock::now();
  std::thread reader([&] {
    v1::StreamSamplesResponse r;
    while (stream->Read(&r)) {
    }
  });
  v1::StreamSamplesRequest req;
  for (const v1::SampleBatch& b : batches) {
    *req.mutable_batch() = b;
    if (!stream->Write(req)) break;
  }
  stream->WritesDone();
  reader.join();
  const grpc::Status status = stream->Finish();
  const double s = std::chrono::duration<double>(Clock::now() - start).count();
  if (!status.ok()) std::fprintf(stderr, "stream failed: %s\n", status.error_message().c_str());
  return s;
}

IngestLoad MakeIngestLoad(int passes) {
  const SimulatedFlight flight = *SimulateFlight(LoadFlightConfig(passes), nullptr);
  IngestLoad load{.batches = Batches(flight, 100), .small = Batches(flight, 9)};
  load.small.resize(std::min<size_t>(load.small.size(), 1000));
  load.samples = static_cast<double>(Samples(load.batches));
  return load;
}

size_t Samples(const std::vector<v1::SampleBatch>& batches) {
  size_t n = 0;
  for (const auto& b : batches) n += b.ihdst().time_ns_size() + b.ins().time_ns_size();
  return n;
}

std::string NewSession(v1::StarrefService::Stub* stub, uint32_t every, const PrepareCall& prepare) {
  grpc::ClientContext ctx;
  if (prepare) prepare(ctx);
  v1::CreateSessionRequest req;
  req.mutable_config()->set_time_scale(v1::TIME_SCALE_TAI);
  req.mutable_config()->mutable_earth_orientation()->set_dut1_s(0);
  req.mutable_config()->set_estimate_every_batches(every);
  v1::CreateSessionResponse resp;
  const grpc::Status s = stub->CreateSession(&ctx, req, &resp);
  if (!s.ok()) std::fprintf(stderr, "CreateSession: %s\n", s.error_message().c_str());
  return resp.session().session_id();
}

std::vector<double> LatenciesUs(v1::StarrefService::Stub* stub, const std::vector<v1::SampleBatch>& batches,
                                uint32_t every, Latency what, const PrepareCall& prepare) {
  const std::string session = NewSession(stub, every, prepare);
  grpc::ClientContext ctx;
  if (prepare) prepare(ctx);
  auto stream = stub->StreamSamples(&ctx);
  v1::StreamSamplesRequest req;
  req.mutable_open()->set_session_id(session);
  stream->Write(req);
  std::mutex mu;
  std::condition_variable acked;
  uint64_t highest = 0;
  bool opened = false;
  std::vector<Clock::time_point> sent(batches.size() + 2);
  std::vector<double> us;
  const auto since = [](Clock::time_point then) {
    return std::chrono::duration<double, std::micro>(Clock::now() - then).count();
  };
  std::thread reader([&] {
    v1::StreamSamplesResponse r;
    while (stream->Read(&r)) {
      std::lock_guard<std::mutex> lock(mu);
      if (r.has_ack()) {
        highest = r.ack().highest_sequence();
        if (what == Latency::kAck && opened && highest < sent.size()) us.push_back(since(sent[highest]));
        opened = true;
        acked.notify_all();
      } else if (r.has_estimate() && what == Latency::kEstimate && r.estimate().highest_sequence() < sent.size()) {
        us.push_back(since(sent[r.estimate().highest_sequence()]));
      }
    }
  });
  {  // the open's own acknowledgement first
    std::unique_lock<std::mutex> lock(mu);
    acked.wait(lock, [&] { return opened; });
  }
  for (const v1::SampleBatch& batch : batches) {  // one batch in flight at a time
    *req.mutable_batch() = batch;
    {
      std::lock_guard<std::mutex> lock(mu);
      sent[batch.sequence()] = Clock::now();
    }
    stream->Write(req);
    std::unique_lock<std::mutex> lock(mu);
    acked.wait(lock, [&] { return highest >= batch.sequence(); });
  }
  stream->WritesDone();
  reader.join();
  stream->Finish();
  std::sort(us.begin(), us.end());
  return us;
}

std::pair<double, double> AckLatencyUs(v1::StarrefService::Stub* stub, const std::vector<v1::SampleBatch>& batches,
                                       const PrepareCall& prepare) {
  const std::vector<double> us = LatenciesUs(stub, batches, 1000000, Latency::kAck, prepare);
  return {Percentile(us, 0.5), Percentile(us, 0.99)};
}

long RssKb() {
  std::ifstream status("/proc/self/status");
  std::string key;
  long value = 0;
  while (status >> key) {
    if (key == "VmRSS:") {
      status >> value;
      return value;
    }
  }
  return 0;
}

}  // namespace starref
