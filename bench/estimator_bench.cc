// estimator_bench — the estimator's costs per epoch: accumulating an epoch into the
// running sums, and one MLE Gauss–Newton iteration, each beside a baseline measured in the same
// run: copying the epoch into storage (the least any running estimator does) and one quaternion
// product with its normalisation.
#include <cstdio>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "bench/load_flight.h"
#include "bench/timing_reporter.h"
#include "benchmark/benchmark.h"
#include "core/estimation.h"
#include "core/flight_assessment.h"
#include "core/sim.h"

namespace starref {
namespace {

const std::vector<EstimationEpoch>& Epochs() {
  static const std::vector<EstimationEpoch> epochs = SimulateEpochs(PaperExperiment(1, 3));  // 7501
  return epochs;
}

void BM_CopyEpoch(benchmark::State& state) {
  const std::vector<EstimationEpoch>& epochs = Epochs();
  std::vector<EstimationEpoch> store;
  store.reserve(epochs.size());
  size_t i = 0;
  for (auto _ : state) {
    if (store.size() == epochs.size()) store.clear();
    store.push_back(epochs[i++ % epochs.size()]);
    benchmark::DoNotOptimize(store.back());
  }
}
BENCHMARK(BM_CopyEpoch);

void BM_QuaternionProduct(benchmark::State& state) {
  const std::vector<EstimationEpoch>& epochs = Epochs();
  Eigen::Quaterniond acc = Eigen::Quaterniond::Identity();
  size_t i = 0;
  for (auto _ : state) {
    acc = (acc * epochs[i++ % epochs.size()].q_ns).normalized();
    benchmark::DoNotOptimize(acc);
  }
}
BENCHMARK(BM_QuaternionProduct);

// Epochs into the running CLS sums, in time order as a live stream delivers them.
void BM_AccumulateEpoch(benchmark::State& state) {
  const std::vector<EstimationEpoch>& epochs = Epochs();
  RunningClsSums sums;
  size_t i = 0;
  for (auto _ : state) {
    sums.Add(epochs[i]);
    if (++i == epochs.size()) i = 0;
  }
  benchmark::DoNotOptimize(sums.K());
}
BENCHMARK(BM_AccumulateEpoch);

// DecouplingEstimator::AddEpochs in batches of 100: the sums and storing the epoch (with the
// page faults of fresh memory; no refinement).
void BM_AddEpochsStored(benchmark::State& state) {
  const std::vector<EstimationEpoch>& epochs = Epochs();
  std::optional<DecouplingEstimator> estimator;
  size_t start = epochs.size();
  for (auto _ : state) {
    if (start + 100 > epochs.size()) {
      state.PauseTiming();
      estimator.emplace(EstimatorOptions{.refine_running = false});
      start = 0;
      state.ResumeTiming();
    }
    estimator->AddEpochs(std::span(epochs).subspan(start, 100));
    start += 100;
  }
}
BENCHMARK(BM_AddEpochsStored);

void BM_MleIteration(benchmark::State& state) {
  const std::vector<EstimationEpoch>& epochs = Epochs();
  const SimulationConfig c = PaperExperiment(1, 3);
  Eigen::Quaterniond qx = QuaternionFromEuler(c.installation), qy = QuaternionFromEuler(c.misalignment);
  for (auto _ : state) {
    auto [x, y] = MleIteration(epochs, qx, qy, c.noise);
    benchmark::DoNotOptimize(x);
    benchmark::DoNotOptimize(y);
  }
  state.SetItemsProcessed(state.iterations() * epochs.size());
}
BENCHMARK(BM_MleIteration);

// The ingest load's flight (bench/load_flight: 300 s), cut as the load driver streams it.
const std::vector<FlightBatch>& LoadBatches() {
  static const std::vector<FlightBatch> batches = CutIntoBatches(*SimulateFlight(LoadFlightConfig(1), nullptr), 100);
  return batches;
}

// One batch into a live session's assessment, as the server applies it once stored: pairing, the
// frame chain, the running estimate and each epoch's errors. Baseline: copying the batch.
void BM_ApplyBatch(benchmark::State& state) {
  const std::vector<FlightBatch>& batches = LoadBatches();
  const EarthOrientationProvider eop(nullptr, EopConstants{.ut1_minus_utc_s = 0.0});
  AssessmentOptions options;
  options.estimator.refine_running = true;
  Warnings warnings;
  std::optional<FlightAssessment> pass;
  size_t next = batches.size();
  for (auto _ : state) {
    if (next == batches.size()) {
      state.PauseTiming();
      pass.emplace(options, eop, 0.0, &warnings);
      next = 0;
      state.ResumeTiming();
    }
    const FlightBatch& b = batches[next++];
    if (!pass->AddIhdst(b.ihdst).ok() || !pass->AddIns(b.ins).ok()) state.SkipWithError("a batch was refused");
  }
}
BENCHMARK(BM_ApplyBatch);

void BM_CopyBatch(benchmark::State& state) {
  const std::vector<FlightBatch>& batches = LoadBatches();
  std::vector<FlightBatch> kept;
  kept.reserve(batches.size());
  size_t next = 0;
  for (auto _ : state) {
    if (next == batches.size()) {
      state.PauseTiming();
      kept.clear();
      next = 0;
      state.ResumeTiming();
    }
    kept.push_back(batches[next++]);
    benchmark::DoNotOptimize(kept.back());
  }
}
BENCHMARK(BM_CopyBatch);

void PrintRatios(const TimingReporter& t) {
  const double copy = t.ns("BM_CopyEpoch"), product = t.ns("BM_QuaternionProduct");
  const double accumulate = t.ns("BM_AccumulateEpoch");
  const double stored = t.ns("BM_AddEpochsStored") / 100;
  const double iteration = t.ns("BM_MleIteration") / static_cast<double>(Epochs().size());
  if (copy == 0 || product == 0 || accumulate == 0 || iteration == 0) return;  // a filtered run
  std::printf("\nper epoch, with baselines from this run:\n");
  std::printf(
      "  accumulate into the running sums: %6.1f ns (target <= 20 ns) = %5.1fx copying the epoch, %5.1fx a quaternion "
      "product\n",
      accumulate, accumulate / copy, accumulate / product);
  std::printf("  ... and storing it (AddEpochs):   %6.1f ns\n", stored);
  std::printf(
      "  one MLE Gauss-Newton iteration:   %6.1f ns (target <= 300 ns) = %5.1fx copying the epoch, %5.1fx a quaternion "
      "product\n",
      iteration, iteration / copy, iteration / product);
  std::printf("  baselines: copy %.1f ns, quaternion product %.1f ns; sizeof(EstimationEpoch) = %zu bytes\n", copy,
              product, sizeof(EstimationEpoch));
  if (const double apply = t.ns("BM_ApplyBatch"), copy_batch = t.ns("BM_CopyBatch"); apply > 0 && copy_batch > 0) {
    std::printf("\nper 100-sample batch of the ingest load: applying it %.2f us = %.0fx copying it (%.2f us)\n",
                apply / 1000, apply / copy_batch, copy_batch / 1000);
  }
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) { return starref::RunWithRatios(argc, argv, starref::PrintRatios); }
