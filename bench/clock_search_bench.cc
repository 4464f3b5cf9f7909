// clock_search_bench — the cost of the coarse clock-offset search on a clean 1-hour flight (25 Hz
// tracker, 100 Hz INS), as a share of the whole assessment of the same flight measured in the same
// run: AssessFlight with the search off (the baseline) and on (what every assessment pays), and
// the search alone (keeping both streams' rates and correlating them over ±1 s).
#include <cstdio>
#include <optional>

#include "benchmark/benchmark.h"
#include "core/clock_offset_search.h"
#include "core/flight_assessment.h"
#include "core/sim.h"

namespace starref {
namespace {

const SimulatedFlight& Flight() {
  static const SimulatedFlight flight = [] {
    SimulationConfig c = PaperExperiment(1, 5);
    c.duration_s = 3600;
    return *SimulateFlight(c, nullptr);
  }();
  return flight;
}

void Assess(benchmark::State& state, double search_s) {
  const SimulatedFlight& f = Flight();
  const EarthOrientationProvider eop(nullptr, {.ut1_minus_utc_s = 0.0, .xp_arcsec = 0.0, .yp_arcsec = 0.0});
  AssessmentOptions options;
  options.time_offset_search_s = search_s;
  for (auto _ : state) {
    absl::StatusOr<AssessmentResult> r = AssessFlight(options, eop, [&](FlightAssessment& pass) -> absl::Status {
      if (absl::Status s = pass.AddIns(f.ins); !s.ok()) return s;
      return pass.AddIhdst(f.ihdst);
    });
    benchmark::DoNotOptimize(r);
  }
}

void BM_AssessHourWithoutSearch(benchmark::State& state) { Assess(state, 0); }
BENCHMARK(BM_AssessHourWithoutSearch)->Unit(benchmark::kMillisecond);

void BM_AssessHourWithSearch(benchmark::State& state) { Assess(state, 1); }
BENCHMARK(BM_AssessHourWithSearch)->Unit(benchmark::kMillisecond);

void BM_SearchAloneHour(benchmark::State& state) {
  const SimulatedFlight& f = Flight();
  for (auto _ : state) {
    RateMagnitudeTrack track;
    for (const IhdstSample& s : f.ihdst) track.AddIhdst(s.t, s.q_is);
    for (const InsSample& s : f.ins) track.AddIns(s.t, s.q_ng);
    std::optional<ClockOffsetFound> found = track.Search(1);
    benchmark::DoNotOptimize(found);
  }
}
BENCHMARK(BM_SearchAloneHour)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starref

BENCHMARK_MAIN();
