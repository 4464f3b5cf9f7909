#include "core/clock_drift.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Dense"

namespace starref {

std::optional<ClockDriftFit> FitClockDrift(const EpochLog& epochs, const std::vector<bool>& outliers,
                                           const Estimate& estimate, double dtau, const NoiseModel& noise,
                                           int64_t reference_ns) {
  if (epochs.size() < 80) return std::nullopt;
  int64_t first = epochs[0].t_ns, last = epochs[0].t_ns;
  for (size_t i = 0; i < epochs.size(); ++i) {
    first = std::min(first, epochs[i].t_ns);
    last = std::max(last, epochs[i].t_ns);
  }
  constexpr int kWindows = 20;
  constexpr double kStepS = 1e-3;
  const double span = static_cast<double>(last - first) + 1;
  struct Window {
    double h = 0, g = 0, cost = 0, t_sum = 0;
    int64_t n = 0;
  };
  std::vector<Window> w(kWindows);
  const Eigen::Matrix3d s_in_g = IhdstCovarianceInG(estimate.q_sg, noise);
  for (size_t i = 0; i < epochs.size(); ++i) {
    if (outliers[i]) continue;
    const EstimationEpoch& ep = epochs[i];
    const int k = std::min(kWindows - 1, static_cast<int>(static_cast<double>(ep.t_ns - first) / span * kWindows));
    Eigen::Matrix3d r_yb;
    const Eigen::Vector3d e = EpochResidual(ep, estimate.q_sg, estimate.q_nnp, dtau, &r_yb);
    const Eigen::Vector3d j = (EpochResidual(ep, estimate.q_sg, estimate.q_nnp, dtau + kStepS, &r_yb) -
                               EpochResidual(ep, estimate.q_sg, estimate.q_nnp, dtau - kStepS, &r_yb)) /
                              (2 * kStepS);
    const Eigen::Matrix3d weight = (s_in_g + EpochInsCovariance(ep)).inverse();
    Window& x = w[k];
    x.h += j.dot(weight * j);
    x.g += j.dot(weight * e);
    x.cost += e.dot(weight * e);
    x.t_sum += static_cast<double>(ep.t_ns - reference_ns) * 1e-9;
    ++x.n;
  }
  // Each window's offset (relative to the pairing) and its variance; then the weighted line.
  std::vector<double> t, tau, var;
  for (const Window& x : w) {
    if (x.n < 20 || !(x.h > 0)) continue;
    const double step = -x.g / x.h;
    const double cost_after = x.cost - x.g * x.g / x.h;
    const double chi2 = cost_after / std::max<double>(1, 3.0 * static_cast<double>(x.n) - 1);
    t.push_back(x.t_sum / static_cast<double>(x.n));
    tau.push_back(dtau + step);
    var.push_back(std::max(1.0, chi2) / x.h);
  }
  if (t.size() < 4) return std::nullopt;
  Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  for (size_t k = 0; k < t.size(); ++k) {
    const Eigen::Vector2d row(1, t[k]);
    a += row * row.transpose() / var[k];
    b += row * tau[k] / var[k];
  }
  const Eigen::Vector2d line = a.ldlt().solve(b);
  double chi2 = 0;
  for (size_t k = 0; k < t.size(); ++k) chi2 += std::pow(tau[k] - line[0] - line[1] * t[k], 2) / var[k];
  const double scale = std::max(1.0, chi2 / static_cast<double>(t.size() - 2));
  const Eigen::Matrix2d covariance = a.inverse() * scale;
  return ClockDriftFit{.drift = line[1],
                       .drift_sigma = std::sqrt(covariance(1, 1)),
                       .offset_at_reference_s = line[0],
                       .windows = static_cast<int>(t.size())};
}

}  // namespace starref
