// conversion_bench — per-sample cost of the inertial → NED conversion.
//
// Baselines measured in the same run: ERFA's full chain per sample (eraC2t06a; eraPnm00b +
// eraGst00b for the paper's model) and the Earth rotation angle alone (eraEra00). The interpolated
// path must be at least 100× faster than the direct one. After the usual table the
// program prints the ratios.
#include <cstdio>
#include <string>

#include "bench/timing_reporter.h"
#include "benchmark/benchmark.h"
#include "core/frames.h"
#include "core/units.h"
#include "erfa.h"

namespace starref {
namespace {

// 25 Hz samples from 2019-08-20T20:00 on, moving along a track as an aircraft would.
constexpr int64_t kStartNs = (58715 - kMjdTaiEpoch) * kNanosPerDay + 72037 * kNanosPerSecond;
constexpr int64_t kStepNs = 40'000'000;

struct Sample {
  TaiTime t;
  GeodeticPosition p;
  EarthOrientation eo;
};

Sample SampleAt(int64_t i) {
  const double s = static_cast<double>(i % 2'160'000) * 0.04;
  return {TaiTime{kStartNs + (i % 2'160'000) * kStepNs},
          {(34.2 + 1e-4 * s) * kDegToRad, (108.9 + 1e-4 * s) * kDegToRad, 4000},
          {-37.16, 0.2 * kArcsecToRad, 0.3 * kArcsecToRad}};
}

void BM_EraOnly(benchmark::State& state) {
  int64_t i = 0;
  for (auto _ : state) {
    const Sample s = SampleAt(i++);
    const JulianDate ut1 = Ut1JulianDate(s.t, s.eo.ut1_minus_tai_s);
    benchmark::DoNotOptimize(eraEra00(ut1.jd1, ut1.jd2));
  }
}
BENCHMARK(BM_EraOnly);

void BM_Direct(benchmark::State& state, FrameModel model) {
  int64_t i = 0;
  for (auto _ : state) {
    const Sample s = SampleAt(i++);
    benchmark::DoNotOptimize(Qne(s.p) * QeiDirect(model, s.t, s.eo));
  }
}
BENCHMARK_CAPTURE(BM_Direct, iau2006, FrameModel::kIau2006);
BENCHMARK_CAPTURE(BM_Direct, paper, FrameModel::kPaper);

void BM_Converter(benchmark::State& state, FrameModel model) {
  ReferenceConverter converter(model);
  int64_t i = 0;
  for (auto _ : state) {
    const Sample s = SampleAt(i++);
    benchmark::DoNotOptimize(converter.Qni(s.t, s.p, s.eo));
  }
}
BENCHMARK_CAPTURE(BM_Converter, iau2006, FrameModel::kIau2006);
BENCHMARK_CAPTURE(BM_Converter, paper, FrameModel::kPaper);

void PrintRatios(const TimingReporter& t) {
  std::printf("\nratios measured in this run (higher is better):\n");
  const double c2t06a = t.ns("BM_Direct/iau2006");
  for (const char* model : {"iau2006", "paper"}) {
    const double direct = t.ns(std::string("BM_Direct/") + model);
    const double interp = t.ns(std::string("BM_Converter/") + model);
    if (direct > 0 && interp > 0 && c2t06a > 0) {
      std::printf(
          "  %-8s interpolated %6.1f ns: %6.1fx faster than eraC2t06a per sample "
          "(target >= 100x), %6.1fx faster than its own direct chain (%.1f ns)\n",
          model, interp, c2t06a / interp, direct / interp, direct);
    }
  }
  if (const double era = t.ns("BM_EraOnly"); era > 0) std::printf("  eraEra00 alone: %.1f ns\n", era);
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) { return starref::RunWithRatios(argc, argv, starref::PrintRatios); }
