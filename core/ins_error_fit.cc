#include "core/ins_error_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "Eigen/Core"
#include "Eigen/LU"
#include "core/ins_error_model.h"
#include "core/units.h"

namespace starref {
namespace {

// The filter runs in arcseconds, where every variance is of order one.
constexpr double kUnit = kArcsecToRad;
constexpr double kDiffuseVariance = 1e10;  // arcsec²: the constant's prior, far wider than any data
constexpr double kFloorArcsec = 1e-3;      // σ and a below this are "none"

using Params = std::array<double, 3>;  // ln σ″, ln τ, ln a″

SlowErrorParameters FromLog(const Params& p, bool schuler) {
  const double max_sigma = kMaxGaussMarkovSigmaDeg * 3600, max_a = kMaxSchulerAmplitudeDeg * 3600;
  return {std::clamp(std::exp(p[0]), kFloorArcsec, max_sigma) * kUnit,
          std::clamp(std::exp(p[1]), kMinGaussMarkovTauS, kMaxGaussMarkovTauS),
          schuler ? std::clamp(std::exp(p[2]), kFloorArcsec, max_a) * kUnit : 0.0};
}

// Nelder–Mead on f over the first n coordinates.
Params Minimize(const std::function<double(const Params&)>& f, Params start, int n, double step) {
  std::vector<Params> simplex(n + 1, start);
  std::vector<double> value(n + 1);
  for (int i = 0; i < n; ++i) simplex[i + 1][i] += step;
  for (int i = 0; i <= n; ++i) value[i] = f(simplex[i]);
  for (int it = 0; it < 400; ++it) {
    std::vector<int> order(n + 1);
    for (int i = 0; i <= n; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return value[a] < value[b]; });
    const int best = order[0], worst = order[n], second = order[n - 1];
    if (std::abs(value[worst] - value[best]) < 1e-5) break;
    Params centroid{0, 0, 0};
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < n; ++k) centroid[k] += simplex[order[i]][k] / n;
    const auto along = [&](double t) {
      Params p = centroid;
      for (int k = 0; k < n; ++k) p[k] = centroid[k] + t * (simplex[worst][k] - centroid[k]);
      return p;
    };
    const Params reflected = along(-1);
    const double fr = f(reflected);
    if (fr < value[best]) {
      const Params expanded = along(-2);
      const double fe = f(expanded);
      if (fe < fr) {
        simplex[worst] = expanded, value[worst] = fe;
      } else {
        simplex[worst] = reflected, value[worst] = fr;
      }
    } else if (fr < value[second]) {
      simplex[worst] = reflected, value[worst] = fr;
    } else {
      const Params contracted = along(fr < value[worst] ? -0.5 : 0.5);
      const double fc = f(contracted);
      if (fc < std::min(fr, value[worst])) {
        simplex[worst] = contracted, value[worst] = fc;
      } else {
        for (int i = 1; i <= n; ++i) {
          Params& p = simplex[order[i]];
          for (int k = 0; k < n; ++k) p[k] = simplex[best][k] + 0.5 * (p[k] - simplex[best][k]);
          value[order[i]] = f(p);
        }
      }
    }
  }
  return simplex[std::min_element(value.begin(), value.end()) - value.begin()];
}

}  // namespace

SlowErrorFilter::SlowErrorFilter(const SlowErrorParameters& p)
    : sigma_(p.gm_sigma_rad / kUnit), a_(p.schuler_amplitude_rad / kUnit), tau_(p.gm_tau_s) {
  x_.setZero();
  cov_ = Eigen::Vector4d(kDiffuseVariance, sigma_ * sigma_, a_ * a_ / 2, a_ * a_ / 2).asDiagonal();
}

void SlowErrorFilter::Add(const BlockMean& mean) {
  using Vector4 = Eigen::Vector4d;
  using Matrix4 = Eigen::Matrix4d;
  if (started_) {
    const double omega = 2 * kPi / kSchulerPeriodS;
    const double dt = std::max(mean.t_s - last_t_, 0.0);
    const double phi = std::exp(-dt / tau_), c = std::cos(omega * dt), s = std::sin(omega * dt);
    Matrix4 f = Matrix4::Identity();
    f(1, 1) = phi;
    f(2, 2) = c, f(2, 3) = s, f(3, 2) = -s, f(3, 3) = c;
    x_ = f * x_;
    cov_ = f * cov_ * f.transpose();
    cov_(1, 1) += sigma_ * sigma_ * (1 - phi * phi);
  }
  const Vector4 h(1, 1, 1, 0);
  const double v = mean.var_rad2 / (kUnit * kUnit);
  const Vector4 ph = cov_ * h;
  const double s = h.dot(ph) + v;
  const double nu = mean.z_rad / kUnit - h.dot(x_);
  const Vector4 gain = ph / s;
  x_ += gain * nu;
  cov_ -= gain * ph.transpose();
  cov_ = (0.5 * (cov_ + cov_.transpose())).eval();
  if (started_) {
    ll_ -= 0.5 * (std::log(2 * kPi * s) + nu * nu / s);
    chi2_ += nu * nu / s;
    ++count_;
  }
  started_ = true;
  last_t_ = mean.t_s;
}

double SlowErrorLogLikelihood(std::span<const BlockMean> series, const SlowErrorParameters& p, double* chi2,
                              long* dof) {
  SlowErrorFilter filter(p);
  for (const BlockMean& b : series) filter.Add(b);
  if (chi2 != nullptr) *chi2 = filter.chi2();
  if (dof != nullptr) *dof = filter.count();
  return filter.log_likelihood();
}

AxisFit FitSlowError(std::span<const BlockMean> series, bool schuler) {
  AxisFit fit{.gm_sigma_sigma_rad = std::numeric_limits<double>::quiet_NaN(),
              .gm_tau_sigma_s = std::numeric_limits<double>::quiet_NaN(),
              .schuler_amplitude_sigma_rad = std::numeric_limits<double>::quiet_NaN()};
  fit.white_log_likelihood = SlowErrorLogLikelihood(series, {0, 600, 0});
  if (series.size() < 10) {
    fit.log_likelihood = fit.white_log_likelihood;
    return fit;
  }
  double mean = 0, m2 = 0;
  for (const BlockMean& b : series) mean += b.z_rad;
  mean /= static_cast<double>(series.size());
  for (const BlockMean& b : series) m2 += (b.z_rad - mean) * (b.z_rad - mean);
  const double spread = std::max(std::sqrt(m2 / static_cast<double>(series.size())) / kUnit, 0.1);
  const int n = schuler ? 3 : 2;
  const auto cost = [&](const Params& p) { return -SlowErrorLogLikelihood(series, FromLog(p, schuler)); };
  Params best{};
  double best_cost = std::numeric_limits<double>::infinity();
  for (const double tau0 : {120.0, 1000.0}) {
    const Params start{std::log(spread), std::log(tau0), std::log(spread / 2)};
    const Params p = Minimize(cost, Minimize(cost, start, n, 0.7), n, 0.2);  // restarted once
    if (const double c = cost(p); c < best_cost) best_cost = c, best = p;
  }
  fit.log_likelihood = -best_cost;
  fit.significant = 2 * (fit.log_likelihood - fit.white_log_likelihood) > kSlowErrorLikelihoodRatio;
  const SlowErrorParameters found = FromLog(best, schuler);
  if (!fit.significant) {
    fit.parameters = {0, found.gm_tau_s, 0};
    fit.log_likelihood = fit.white_log_likelihood;
    return fit;
  }
  fit.parameters = found;
  // Pinned at the floor means absent: a process of 0.001″ changes nothing.
  if (found.gm_sigma_rad <= 1.001 * kFloorArcsec * kUnit) fit.parameters.gm_sigma_rad = 0;
  if (found.schuler_amplitude_rad <= 1.001 * kFloorArcsec * kUnit) fit.parameters.schuler_amplitude_rad = 0;
  fit.sigma_at_bound = found.gm_sigma_rad >= 0.999 * kMaxGaussMarkovSigmaDeg * kDegToRad;
  fit.tau_at_bound = fit.parameters.gm_sigma_rad > 0 && found.gm_tau_s <= 1.001 * kMinGaussMarkovTauS;
  fit.schuler_at_bound = schuler && found.schuler_amplitude_rad >= 0.999 * kMaxSchulerAmplitudeDeg * kDegToRad;
  // The curvature of −ln L in the log parameters, by central differences.
  constexpr double h = 0.05;
  Eigen::Matrix3d hess = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) {
      const auto at = [&](double di, double dj) {
        Params p = best;
        p[i] += di;
        p[j] += dj;
        return cost(p);
      };
      hess(i, j) = hess(j, i) = (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4 * h * h);
    }
  }
  const Eigen::MatrixXd sub = hess.topLeftCorner(n, n);
  Eigen::FullPivLU<Eigen::MatrixXd> lu(sub);
  if (lu.isInvertible()) {
    const Eigen::MatrixXd c = lu.inverse();
    const auto sd = [&](int i, double value) {
      return c(i, i) > 0 ? value * std::sqrt(c(i, i)) : std::numeric_limits<double>::quiet_NaN();
    };
    if (fit.parameters.gm_sigma_rad > 0) {
      fit.gm_sigma_sigma_rad = sd(0, fit.parameters.gm_sigma_rad);
      fit.gm_tau_sigma_s = sd(1, fit.parameters.gm_tau_s);
    }
    if (schuler && fit.parameters.schuler_amplitude_rad > 0) {
      fit.schuler_amplitude_sigma_rad = sd(2, fit.parameters.schuler_amplitude_rad);
    }
  }
  return fit;
}

}  // namespace starref
