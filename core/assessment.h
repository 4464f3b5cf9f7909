// assessment.h — the INS attitude errors before and after compensation (design §7).
//
// Reference INS attitude after compensation: C_g^n = A_i X̂; compensated INS attitude: Ŷ B_i.
// Before compensation the INS's own report B_i is compared with the tracker's A_i directly.
// The absolute measurement error (AME, the paper's Eq. 40) of an epoch is the Z-Y-X Euler-angle
// difference measured − reference per axis, wrapped to (−π, π]; beside it, the rotation vector of
// reference ᵀ · measured (g frame). Summaries per axis: count, mean, standard deviation (n − 1),
// RMS, max |·| and the 50/95/99th percentiles of |·| (linear between order statistics).
#ifndef STARREF_CORE_ASSESSMENT_H_
#define STARREF_CORE_ASSESSMENT_H_

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "Eigen/Geometry"
#include "core/rotation.h"

namespace starref {

struct EpochError {
  int64_t t_ns = 0;
  EulerZyx before;                  // Euler(B) − Euler(A), rad
  EulerZyx after;                   // Euler(Ŷ B) − Euler(A X̂), rad
  Eigen::Vector3d rotation_before;  // Log(Aᵀ B), rad
  Eigen::Vector3d rotation_after;   // Log((A X̂)ᵀ Ŷ B), rad
  // A X̂ = C_g^n: the INS body in the true navigation frame as the tracker, through the estimated
  // installation, shows it (the reference the INS is judged against).
  Eigen::Quaterniond q_ng_reference = Eigen::Quaterniond::Identity();
  bool outlier = false;
};

EpochError ComputeEpochError(int64_t t_ns, const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                             const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp);

// For display: at most `max_points` of `all` (0: all), evenly spaced in index, the first and the
// last kept. Statistics are never taken from what it keeps.
template <class T>
std::vector<T> KeepEvenlySpaced(std::vector<T> all, size_t max_points) {
  const size_t n = all.size();
  if (max_points == 0 || n <= max_points) return all;
  std::vector<T> kept;
  kept.reserve(max_points);
  if (max_points == 1) {
    kept.push_back(std::move(all.front()));
    return kept;
  }
  for (size_t k = 0; k < max_points; ++k) {
    // round(k (n − 1) / (max − 1)): strictly increasing because n > max_points.
    const size_t i = (2 * k * (n - 1) + (max_points - 1)) / (2 * (max_points - 1));
    kept.push_back(std::move(all[i]));
  }
  return kept;
}

// Only the after-compensation Euler difference of ComputeEpochError (half its cost).
EulerZyx AfterCompensationError(const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                                const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp);

struct AxisStatistics {
  int64_t count = 0;
  double mean = 0, std = 0, rms = 0, max_abs = 0;  // rad
  // The percentiles of |error| need every value: only the final summary has them, never a
  // running estimate (absent, not zero).
  std::optional<double> p50_abs, p95_abs, p99_abs;  // rad
};

struct AttitudeErrorStatistics {
  AxisStatistics roll, pitch, yaw;
};

// Collects per-axis values (as float: 24 bytes an epoch; 6e-8 relative is far below what the
// percentiles need) and summarises them.
class AttitudeErrorAccumulator {
 public:
  void Reserve(size_t n);
  void Add(const EulerZyx& error);
  AttitudeErrorStatistics Summarize() const;
  int64_t count() const { return static_cast<int64_t>(values_[0].size()); }
  // The values of one axis (0 roll, 1 pitch, 2 yaw), in the order they were added.
  std::span<const float> values(int axis) const { return values_[axis]; }

 private:
  std::array<std::vector<float>, 3> values_;
};

// Running statistics without keeping the values (Welford): count, mean, std, RMS and max |·|;
// the percentiles need every value and are left 0. O(1) an epoch, for live sessions.
class RunningAttitudeErrorStatistics {
 public:
  void Add(const EulerZyx& error);
  AttitudeErrorStatistics Summarize() const;

 private:
  struct Axis {
    int64_t n = 0;
    double mean = 0, m2 = 0, sum_sq = 0, max_abs = 0;
    void Add(double v);
    AxisStatistics Summarize() const;
  };
  Axis roll_, pitch_, yaw_;
};

// Statistics of one axis' values (exposed for tests).
AxisStatistics SummarizeAxis(std::vector<double> values);
AxisStatistics SummarizeAxis(const std::vector<float>& values);

}  // namespace starref

#endif  // STARREF_CORE_ASSESSMENT_H_
