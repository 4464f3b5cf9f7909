// load_common.h — what the end-to-end load drivers share: a simulated flight cut into batches,
// a session, a stream pushed as fast as flow control allows, percentiles, resident memory.
#ifndef STARREF_BENCH_LOAD_COMMON_H_
#define STARREF_BENCH_LOAD_COMMON_H_

#include <chrono>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "grpcpp/grpcpp.h"

#include "bench/bench_args.h"
#include "bench/load_flight.h"
#include "core/sim.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {

using Clock = std::chrono::steady_clock;

// The drivers' load: that flight as batches of 100 samples, and its first 1,000 batches of
// 1 IHDST + 8 INS samples (one epoch's worth, for latencies).
struct IngestLoad {
  std::vector<v1::SampleBatch> batches, small;
  double samples = 0;  // in `batches`
};
IngestLoad MakeIngestLoad(int passes);

// The flight as batches of `per_batch` samples in time order.
std::vector<v1::SampleBatch> Batches(const SimulatedFlight& f, size_t per_batch);
size_t Samples(const std::vector<v1::SampleBatch>& batches);

// Prepares every call's context (a bearer token, say); may be empty.
using PrepareCall = std::function<void(grpc::ClientContext&)>;

// A session in TAI with UT1-UTC = 0, a running estimate every `every` batches.
std::string NewSession(v1::StarrefService::Stub* stub, uint32_t every, const PrepareCall& prepare = {});

// Streams every batch as fast as flow control allows; returns seconds.
double Stream(v1::StarrefService::Stub* stub, const std::string& session, const std::vector<v1::SampleBatch>& batches,
              const PrepareCall& prepare = {});

// One batch in flight at a time into a new session with a running estimate every `every` batches:
// the time from each Write to its acknowledgement (sent once the batch is committed) or to the
// running estimate it brings, sorted, microseconds.
enum class Latency { kAck, kEstimate };
std::vector<double> LatenciesUs(v1::StarrefService::Stub* stub, const std::vector<v1::SampleBatch>& batches,
                                uint32_t every, Latency what, const PrepareCall& prepare = {});
// The acknowledgement's, p50 and p99 in microseconds.
std::pair<double, double> AckLatencyUs(v1::StarrefService::Stub* stub, const std::vector<v1::SampleBatch>& batches,
                                       const PrepareCall& prepare = {});

long RssKb();

}  // namespace starref

#endif  // STARREF_BENCH_LOAD_COMMON_H_
