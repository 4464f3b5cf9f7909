#include "bench/load_common.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <thread>

#include "grpcpp/grpcpp.h"
#include "proto/translation.h"

namespace starref {

std::vector<v1::SampleBatch> Batches(const SimulatedFlight& f, int passes, size_t per_batch, double duration_s) {
  std::vector<v1::SampleBatch> out;
  uint64_t seq = 0;
  for (int p = 0; p < passes; ++p) {
    const int64_t shift = static_cast<int64_t>(p * (duration_s + 1) * 1e9);
    size_t i = 0, k = 0;
    while (i < f.ihdst.size() || k < f.ins.size()) {
      v1::SampleBatch b;
      b.set_sequence(++seq);
      for (size_t n = 0; n < per_batch && (i < f.ihdst.size() || k < f.ins.size()); ++n) {
        if (k < f.ins.size() && (i == f.ihdst.size() || f.ins[k].t <= f.ihdst[i].t)) {
          InsSample s = f.ins[k++];
          s.t.ns += shift;
          (void)InsToProto(s, TimeScale::kTai, b.mutable_ins());
        } else {
          IhdstSample s = f.ihdst[i++];
          s.t.ns += shift;
          (void)IhdstToProto(s, TimeScale::kTai, b.mutable_ihdst());
        }
      }
      out.push_back(std::move(b));
    }
  }
  return out;
}

double Stream(v1::StarrefService::Stub* stub, const std::string& session, const std::vector<v1::SampleBatch>& batches) {
  grpc::ClientContext ctx;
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

size_t Samples(const std::vector<v1::SampleBatch>& batches) {
  size_t n = 0;
  for (const auto& b : batches) n += b.ihdst().time_ns_size() + b.ins().time_ns_size();
  return n;
}

std::string NewSession(v1::StarrefService::Stub* stub, uint32_t every) {
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.mutable_config()->set_time_scale(v1::TIME_SCALE_TAI);
  req.mutable_config()->mutable_earth_orientation()->set_dut1_s(0);
  req.mutable_config()->set_estimate_every_batches(every);
  v1::CreateSessionResponse resp;
  const grpc::Status s = stub->CreateSession(&ctx, req, &resp);
  if (!s.ok()) std::fprintf(stderr, "CreateSession: %s\n", s.error_message().c_str());
  return resp.session().session_id();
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
