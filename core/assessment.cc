#include "core/assessment.h"

#include <algorithm>
#include <cmath>

namespace starref {
namespace {

EulerZyx Difference(const Eigen::Quaterniond& measured, const Eigen::Quaterniond& reference) {
  const EulerZyx m = EulerFromQuaternion(measured), r = EulerFromQuaternion(reference);
  return {WrapPi(m.roll - r.roll), WrapPi(m.pitch - r.pitch), WrapPi(m.yaw - r.yaw)};
}

// Linear interpolation between order statistics at rank p·(n − 1) of sorted values.
double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  const double rank = p * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(rank));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (rank - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

}  // namespace

EulerZyx AfterCompensationError(const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                                const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp) {
  return Difference(q_nnp * q_npg, q_ns * q_sg);
}

EpochError ComputeEpochError(int64_t t_ns, const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                             const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp) {
  const Eigen::Quaterniond reference = q_ns * q_sg;   // A X̂
  const Eigen::Quaterniond measured = q_nnp * q_npg;  // Ŷ B
  EpochError e;
  e.t_ns = t_ns;
  e.before = Difference(q_npg, q_ns);
  e.after = AfterCompensationError(q_ns, q_npg, q_sg, q_nnp);
  e.rotation_before = LogSo3(q_ns.conjugate() * q_npg);
  e.rotation_after = LogSo3(reference.conjugate() * measured);
  e.q_ng_reference = reference;
  return e;
}

void AttitudeErrorAccumulator::Reserve(size_t n) {
  for (auto& v : values_) v.reserve(n);
}

void AttitudeErrorAccumulator::Add(const EulerZyx& error) {
  values_[0].push_back(static_cast<float>(error.roll));
  values_[1].push_back(static_cast<float>(error.pitch));
  values_[2].push_back(static_cast<float>(error.yaw));
}

void RunningAttitudeErrorStatistics::Axis::Add(double v) {
  ++n;
  const double delta = v - mean;
  mean += delta / static_cast<double>(n);
  m2 += delta * (v - mean);
  sum_sq += v * v;
  max_abs = std::max(max_abs, std::abs(v));
}

AxisStatistics RunningAttitudeErrorStatistics::Axis::Summarize() const {
  AxisStatistics s;
  s.count = n;
  if (n == 0) return s;
  s.mean = mean;
  s.std = n > 1 ? std::sqrt(m2 / static_cast<double>(n - 1)) : 0;
  s.rms = std::sqrt(sum_sq / static_cast<double>(n));
  s.max_abs = max_abs;
  return s;
}

void RunningAttitudeErrorStatistics::Add(const EulerZyx& e) {
  roll_.Add(e.roll);
  pitch_.Add(e.pitch);
  yaw_.Add(e.yaw);
}

AttitudeErrorStatistics RunningAttitudeErrorStatistics::Summarize() const {
  return {roll_.Summarize(), pitch_.Summarize(), yaw_.Summarize()};
}

AxisStatistics SummarizeAxis(const std::vector<float>& values) {
  return SummarizeAxis(std::vector<double>(values.begin(), values.end()));
}

AttitudeErrorStatistics AttitudeErrorAccumulator::Summarize() const {
  return {SummarizeAxis(values_[0]), SummarizeAxis(values_[1]), SummarizeAxis(values_[2])};
}

AxisStatistics SummarizeAxis(std::vector<double> values) {
  AxisStatistics s;
  s.count = static_cast<int64_t>(values.size());
  if (values.empty()) return s;
  double sum = 0, sum_sq = 0;
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
  }
  const double n = static_cast<double>(values.size());
  s.mean = sum / n;
  s.rms = std::sqrt(sum_sq / n);
  double dev = 0;  // two passes: no cancellation when the mean is large against the spread
  for (double v : values) dev += (v - s.mean) * (v - s.mean);
  s.std = values.size() > 1 ? std::sqrt(dev / (n - 1)) : 0;
  for (double& v : values) v = std::abs(v);
  std::sort(values.begin(), values.end());
  s.max_abs = values.back();
  s.p50_abs = Percentile(values, 0.50);
  s.p95_abs = Percentile(values, 0.95);
  s.p99_abs = Percentile(values, 0.99);
  return s;
}

}  // namespace starref
