// timing_reporter.h — a console reporter that also keeps each benchmark's time per iteration, so
// that a benchmark program can print ratios against baselines measured in the same run.
#ifndef STARREF_BENCH_TIMING_REPORTER_H_
#define STARREF_BENCH_TIMING_REPORTER_H_

#include <functional>
#include <map>
#include <string>

#include "benchmark/benchmark.h"

namespace starref {

class TimingReporter : public benchmark::ConsoleReporter {
 public:
  TimingReporter() : ConsoleReporter(OO_Tabular) {}  // no colour codes in logs
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) ns_[r.benchmark_name()] = r.GetAdjustedRealTime();
  }
  // Nanoseconds per iteration of `name`, 0 when it did not run (a filtered run).
  double ns(const std::string& name) const {
    const auto it = ns_.find(name);
    return it == ns_.end() ? 0.0 : it->second;
  }

 private:
  std::map<std::string, double> ns_;
};

// main() of a benchmark program: runs the benchmarks, then `report` prints the ratios.
inline int RunWithRatios(int argc, char** argv, const std::function<void(const TimingReporter&)>& report) {
  benchmark::Initialize(&argc, argv);
  TimingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  report(reporter);
  benchmark::Shutdown();
  return 0;
}

}  // namespace starref

#endif  // STARREF_BENCH_TIMING_REPORTER_H_
