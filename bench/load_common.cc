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

std::pair<double, double> AckLatencyUs(v1::StarrefService::Stub* stub, const std::vector<v1::SampleBatch>& batches,
                                       const PrepareCall& prepare) {
  const std::string session = NewSession(stub, 1000000, prepare);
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
  std::thread reader([&] {
    v1::StreamSamplesResponse r;
    while (stream->Read(&r)) {
      if (!r.has_ack()) continue;
      std::lock_guard<std::mutex> lock(mu);
      highest = r.ack().highest_sequence();
      opened = true;
      acked.notify_all();
    }
  });
  {  // the open's own acknowledgement first
    std::unique_lock<std::mutex> lock(mu);
    acked.wait(lock, [&] { return opened; });
  }
  std::vector<double> us;
  for (const v1::SampleBatch& batch : batches) {
    *req.mutable_batch() = batch;
    const auto sent = Clock::now();
    stream->Write(req);
    std::unique_lock<std::mutex> lock(mu);
    acked.wait(lock, [&] { return highest >= batch.sequence(); });
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - sent).count());
  }
  stream->WritesDone();
  reader.join();
  stream->Finish();
  std::sort(us.begin(), us.end());
  return {Percentile(us, 0.5), Percentile(us, 0.99)};
}

double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  const size_t i = std::min(sorted.size() - 1, static_cast<size_t>(q * static_cast<double>(sorted.size())));
  return sorted[i];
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
