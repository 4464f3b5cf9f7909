// bench_args.h — what every bench driver shares: its positional arguments and the statistics of
// its rounds.
#ifndef STARREF_BENCH_BENCH_ARGS_H_
#define STARREF_BENCH_BENCH_ARGS_H_

#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

namespace starref {

// argv[i] as a number, `fallback` when absent; never below `min`.
inline int IntArg(int argc, char** argv, int i, int fallback, int min = 1) {
  return argc > i ? std::max(min, std::atoi(argv[i])) : fallback;
}
inline double DoubleArg(int argc, char** argv, int i, double fallback, double min) {
  return argc > i ? std::max(min, std::atof(argv[i])) : fallback;
}
inline std::string TextArg(int argc, char** argv, int i, const std::string& fallback = "") {
  return argc > i ? argv[i] : fallback;
}

// The value below which `q` (0..1) of the sorted `values` lie.
inline double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  const size_t i = std::min(sorted.size() - 1, static_cast<size_t>(q * static_cast<double>(sorted.size())));
  return sorted[i];
}

inline double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return Percentile(values, 0.5);
}

}  // namespace starref

#endif  // STARREF_BENCH_BENCH_ARGS_H_
