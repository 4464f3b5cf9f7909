// load_flight.h — the flight every load benchmark streams, cut into batches as a ground station
// sends them; core types only, so that the core's own benchmarks apply the same batches as the
// end-to-end drivers (bench/load_common) stream.
#ifndef STARREF_BENCH_LOAD_FLIGHT_H_
#define STARREF_BENCH_LOAD_FLIGHT_H_

#include <cstddef>
#include <vector>

#include "core/sim.h"

namespace starref {

// The drivers' flight: the paper's experiment (25 Hz IHDST, 200 Hz INS), `passes` × 300 s long.
// One flight, not copies of a 300 s one shifted in time: a copy's inertial attitudes no longer
// agree with the Earth's rotation at its new times, and such data (degrees off) keeps the
// estimator re-linearising as no real flight does.
SimulationConfig LoadFlightConfig(int passes);

// The samples of one batch, each stream in time order.
struct FlightBatch {
  std::vector<IhdstSample> ihdst;
  std::vector<InsSample> ins;
};

// The flight as batches of `per_batch` samples, the two streams interleaved in time order.
std::vector<FlightBatch> CutIntoBatches(const SimulatedFlight& f, size_t per_batch);

}  // namespace starref

#endif  // STARREF_BENCH_LOAD_FLIGHT_H_
