#include "bench/load_flight.h"

namespace starref {

SimulationConfig LoadFlightConfig(int passes) {
  SimulationConfig c = PaperExperiment(1, 1);
  c.ins_rate_hz = 200;
  c.duration_s *= passes;
  return c;
}

std::vector<FlightBatch> CutIntoBatches(const SimulatedFlight& f, size_t per_batch) {
  std::vector<FlightBatch> out;
  size_t i = 0, k = 0;
  while (i < f.ihdst.size() || k < f.ins.size()) {
    FlightBatch b;
    for (size_t n = 0; n < per_batch && (i < f.ihdst.size() || k < f.ins.size()); ++n) {
      if (k < f.ins.size() && (i == f.ihdst.size() || f.ins[k].t <= f.ihdst[i].t)) {
        b.ins.push_back(f.ins[k++]);
      } else {
        b.ihdst.push_back(f.ihdst[i++]);
      }
    }
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace starref
