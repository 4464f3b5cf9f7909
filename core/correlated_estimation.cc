#include "core/correlated_estimation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Cholesky"
#include "core/rotation.h"
#include "core/units.h"

namespace starref {
namespace {

// The filter runs in arcseconds (and milliseconds for δτ), where its numbers are of order one.
constexpr double kAngleUnit = kArcsecToRad;
constexpr double kTauUnit = 1e-3;

// E(roll, pitch) of the INS's Euler-angle noise (noise_model.h) from its attitude matrix, without
// trigonometry: row 2 of C_g^n' is (−sin θ, cos θ sin φ, cos θ cos φ).
Eigen::Matrix3d EulerRateMatrix(const Eigen::Quaterniond& q_npg) {
  const Eigen::Matrix3d c = q_npg.toRotationMatrix();
  const double sp = -c(2, 0), cp = std::max(std::sqrt(std::max(1 - sp * sp, 0.0)), 1e-9);
  Eigen::Matrix3d e;
  e << 1, 0, -sp,  //
      0, c(2, 2) / cp, c(2, 1),  //
      0, -c(2, 1) / cp, c(2, 2);
  return e;
}

Eigen::Matrix3d InsWhiteCovariance(const Eigen::Matrix3d& e, const Eigen::Vector3d& white_rad) {
  return e * white_rad.cwiseAbs2().asDiagonal() * e.transpose();
}

// The variance of an epoch's residual less its block's median, as a share of the residual's own:
// var(e − med) = σ² (1 + π/(2n) − 2/n) for n normal values.
double MedianRemovedShare(int n) { return n > 1 ? 1 - (2 - kPi / 2) / n : 1; }

double Median(std::vector<double>* v) {
  const size_t mid = v->size() / 2;
  std::nth_element(v->begin(), v->begin() + mid, v->end());
  return (*v)[mid];
}

// What one pass over the epochs gives.
struct PassResult {
  int64_t flagged = 0;
  bool changed = false;
  double fast_chi2 = 0;  // under the declared white noise
  int64_t fast_dof = 0;
  Eigen::Vector3d white_euler_rad = Eigen::Vector3d::Zero();  // fitted from the fast residuals
  bool white_fitted = false;
};

struct PassSettings {
  Eigen::Quaterniond q_sg, q_nnp;
  double dtau = 0;
  Eigen::Vector3d white_euler_rad;  // the INS white level of the gate and the weights
  double gate2 = std::numeric_limits<double>::infinity();
  bool gate = false;  // flag outliers in this pass
  const std::vector<bool>* excluded = nullptr;  // epochs left out whatever the gate says
};

// One pass in blocks: the fast residuals, the gate, the white level's regression and the blocks'
// normal equations (of the epochs not flagged).
PassResult Pass(const EpochLog& epochs, const std::vector<uint32_t>& order, const NoiseModel& declared,
                const PassSettings& s, int64_t block_ns, std::vector<bool>* outliers, ResidualBlocks* blocks) {
  PassResult r;
  const Eigen::Matrix3d s_in_g = IhdstCovarianceInG(s.q_sg, declared);
  Eigen::Matrix3d reg_xx = Eigen::Matrix3d::Zero();
  Eigen::Vector3d reg_xy = Eigen::Vector3d::Zero();
  struct Item {
    Eigen::Vector3d e, e_n;
    Eigen::Matrix3d r_yb, euler_rate;
  };
  std::vector<Item> items;
  std::vector<double> column;
  const size_t count = order.size();
  const int64_t first_ns = count == 0 ? 0 : epochs[order[0]].t_ns;
  size_t begin = 0;
  while (begin < count) {
    const int64_t k = (epochs[order[begin]].t_ns - first_ns) / block_ns;
    size_t end = begin + 1;
    while (end < count && (epochs[order[end]].t_ns - first_ns) / block_ns == k) ++end;
    items.clear();
    for (size_t j = begin; j < end; ++j) {
      const EstimationEpoch& ep = epochs[order[j]];
      Item it;
      it.e = EpochResidual(ep, s.q_sg, s.q_nnp, s.dtau, &it.r_yb);
      it.e_n = it.r_yb * it.e;
      it.euler_rate = EulerRateMatrix(ep.q_npg);
      items.push_back(it);
    }
    const int n = static_cast<int>(items.size());
    Eigen::Vector3d median_n = Eigen::Vector3d::Zero();
    for (int a = 0; a < 3 && n > 1; ++a) {
      column.clear();
      for (const Item& it : items) column.push_back(it.e_n[a]);
      median_n[a] = Median(&column);
    }
    const double share = MedianRemovedShare(n);
    int used = 0;
    for (int j = 0; j < n; ++j) {
      const size_t i = order[begin + j];
      const EstimationEpoch& ep = epochs[i];
      const Item& it = items[j];
      const Eigen::Matrix3d sigma = s_in_g + InsWhiteCovariance(it.euler_rate, s.white_euler_rad);
      if (s.gate && n > 1) {
        const Eigen::Vector3d fast_g = it.r_yb.transpose() * (it.e_n - median_n);
        const double d2 = fast_g.dot((share * sigma).ldlt().solve(fast_g));
        const bool flag = d2 > s.gate2;
        r.changed = r.changed || flag != (*outliers)[i];
        (*outliers)[i] = flag;
      }
      if (s.excluded != nullptr && (*s.excluded)[i]) (*outliers)[i] = true;
      if ((*outliers)[i]) {
        ++r.flagged;
        continue;
      }
      ++used;
      if (n > 1) {
        const Eigen::Vector3d fast_g = it.r_yb.transpose() * (it.e_n - median_n);
        const Eigen::Matrix3d declared_sigma = s_in_g + ep.ins_averaging * EpochInsCovariance(ep);
        r.fast_chi2 += fast_g.dot((share * declared_sigma).ldlt().solve(fast_g));
        // E[f_j²] = share · (Σ_s,jj + a Σ_l E_jl² σ_l²): linear in the σ_l².
        for (int row = 0; row < 3; ++row) {
          const Eigen::Vector3d x = share * ep.ins_averaging * it.euler_rate.row(row).transpose().cwiseAbs2();
          const double y = fast_g[row] * fast_g[row] - share * s_in_g(row, row);
          reg_xx += x * x.transpose();
          reg_xy += x * y;
        }
      }
      if (blocks != nullptr) blocks->Add(ep.t_ns, it.e, it.r_yb, sigma.inverse(), ep.rate_g.cast<double>());
    }
    if (used > 1) r.fast_dof += 3 * (used - 1);
    begin = end;
  }
  if (reg_xx.trace() > 0) {
    const Eigen::Vector3d var = reg_xx.ldlt().solve(reg_xy);
    for (int l = 0; l < 3; ++l) {
      // A level that the data do not resolve, or a negative one, keeps a tenth of the declared.
      const double floor = 0.01 * declared.ins_euler_rad[l] * declared.ins_euler_rad[l];
      r.white_euler_rad[l] = std::sqrt(std::isfinite(var[l]) ? std::max(var[l], floor) : floor);
    }
    r.white_fitted = true;
  }
  return r;
}

}  // namespace

void ResidualBlock::Add(double epoch_t_s, const Eigen::Vector3d& e, const Eigen::Matrix3d& r_yb, const Eigen::Matrix3d& w,
                        const Eigen::Vector3d& rate_g) {
  // J = [−I, C(YB)ᵀ, −ω]: the residual's derivative in (δx, δy, δτ).
  Eigen::Matrix<double, 3, 7> j;
  j << -Eigen::Matrix3d::Identity(), r_yb.transpose(), -rate_g;
  const Eigen::Matrix<double, 3, 7> wj = w * j;
  h.noalias() += j.transpose() * wj;
  g.noalias() += wj.transpose() * e;
  const Eigen::Vector3d e_n = r_yb * e;
  sum_n += e_n;
  sum_sq_n += e_n.cwiseAbs2();
  sum_t_s += epoch_t_s;
  ++count;
  t_s = sum_t_s / count;
}

void ResidualBlocks::Add(int64_t t_ns, const Eigen::Vector3d& e, const Eigen::Matrix3d& r_yb,
                         const Eigen::Matrix3d& w, const Eigen::Vector3d& rate_g) {
  const int64_t k = (t_ns - first_ns_) / block_ns_;
  if (k != current_ || blocks_.empty()) {
    blocks_.emplace_back();
    current_ = k;
  }
  blocks_.back().Add(static_cast<double>(t_ns - first_ns_) * 1e-9, e, r_yb, w, rate_g);
}

Eigen::Vector3d ResidualBlocks::WithinBlockVariance() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int64_t dof = 0;
  for (const ResidualBlock& b : blocks_) {
    if (b.count < 2) continue;
    sum += b.sum_sq_n - b.sum_n.cwiseAbs2() / b.count;
    dof += b.count - 1;
  }
  return dof > 0 ? Eigen::Vector3d(sum / static_cast<double>(dof)) : Eigen::Vector3d::Zero();
}

std::vector<BlockMean> ResidualBlocks::Series(int axis, double white_var_rad2, size_t max_points) const {
  // Merged in runs of `run` blocks so that at most max_points remain.
  const size_t run = std::max<size_t>(1, (blocks_.size() + max_points - 1) / std::max<size_t>(max_points, 1));
  std::vector<BlockMean> out;
  out.reserve(blocks_.size() / run + 1);
  for (size_t k = 0; k < blocks_.size(); k += run) {
    double sum = 0, sum_t = 0;
    int count = 0;
    for (size_t m = k; m < std::min(k + run, blocks_.size()); ++m) {
      sum += blocks_[m].sum_n[axis];
      sum_t += blocks_[m].sum_t_s;
      count += blocks_[m].count;
    }
    if (count == 0) continue;
    out.push_back({sum_t / count, sum / count, white_var_rad2 / count});
  }
  return out;
}

int64_t BlockLengthNs(double spacing_s) {
  const double s = std::isfinite(spacing_s) && spacing_s > 0 ? std::max(1.0, 8 * spacing_s) : 1.0;
  return static_cast<int64_t>(std::llround(s * 1e9));
}

ConstantsFilter::ConstantsFilter(int nc, const InsErrorModel& model, double block_s) : nc_(nc), model_(model) {
  for (int a = 0; a < 3; ++a) {
    if (model.gm_sigma_rad[a] > 0 && block_s > 0) {
      wander_sd_[a] = model.gm_sigma_rad[a] / kAngleUnit * std::sqrt(2 * block_s / (12 * model.gm_tau_s[a]));
    }
  }
  for (int a = 0; a < 3; ++a) {
    if (model.gm_sigma_rad[a] > 0) states_.push_back({a, State::kGaussMarkov});
  }
  for (int a = 0; a < 2; ++a) {
    if (model.schuler_amplitude_rad[a] > 0) {
      states_.push_back({a, State::kSchulerSin});
      states_.push_back({a, State::kSchulerCos});
    }
  }
  const int ns = static_cast<int>(states_.size()), n = nc + ns;
  unit_.resize(n);
  for (int i = 0; i < n; ++i) unit_[i] = i == 6 ? kTauUnit : kAngleUnit;
  m_ = Eigen::MatrixXd::Zero(nc, n);
  m_.leftCols(nc).setIdentity();
  for (int s = 0; s < ns; ++s) {
    if (states_[s].kind != State::kSchulerCos) m_(3 + states_[s].axis, nc + s) = 1;
  }
  // Information form (Λ = P⁻¹, η = Λ x) throughout, so that the constants start with no
  // information at all rather than a wide prior that would bias a weakly determined Y₀.
  lambda_ = Eigen::MatrixXd::Zero(n, n);
  eta_ = Eigen::VectorXd::Zero(n);
  for (int s = 0; s < ns; ++s) {
    const int a = states_[s].axis;
    if (states_[s].kind == State::kGaussMarkov) {
      lambda_(nc + s, nc + s) = 1 / std::pow(model.gm_sigma_rad[a] / kAngleUnit, 2);
      noisy_.push_back(nc + s);
    } else {
      lambda_(nc + s, nc + s) = 2 / std::pow(model.schuler_amplitude_rad[a] / kAngleUnit, 2);
    }
  }
}

void ConstantsFilter::Predict(double dt) {
  const int ns = static_cast<int>(states_.size()), n = nc_ + ns, nq = static_cast<int>(noisy_.size());
  const double omega = 2 * kPi / kSchulerPeriodS;
  // Λ' = L M, η' = L F⁻ᵀ η with M = F⁻ᵀ Λ F⁻¹ and L = I − M G (Gᵀ M G + Q⁻¹)⁻¹ Gᵀ.
  Eigen::MatrixXd f_inv_t = Eigen::MatrixXd::Identity(n, n);
  Eigen::VectorXd q_inv = Eigen::VectorXd::Zero(nq);
  std::vector<int> reset;  // states whose memory is gone (a gap of many τ)
  for (int s = 0, k = 0; s < ns; ++s) {
    const int a = states_[s].axis, i = nc_ + s;
    if (states_[s].kind == State::kGaussMarkov) {
      const double phi = std::exp(-dt / model_.gm_tau_s[a]);
      const double var = std::pow(model_.gm_sigma_rad[a] / kAngleUnit, 2);
      if (phi < 1e-3) {
        reset.push_back(i);
        q_inv[k++] = 1 / var;
        continue;
      }
      f_inv_t(i, i) = 1 / phi;
      q_inv[k++] = 1 / (var * (1 - phi * phi));
    } else if (states_[s].kind == State::kSchulerSin) {
      const double c = std::cos(omega * dt), sn = std::sin(omega * dt);
      // A rotation: F⁻ᵀ = F.
      f_inv_t(i, i) = c, f_inv_t(i, i + 1) = sn, f_inv_t(i + 1, i) = -sn, f_inv_t(i + 1, i + 1) = c;
    }
  }
  for (int i : reset) {
    // Marginalise the state out (its Schur complement); the prediction gives it its prior afresh.
    const double lii = lambda_(i, i);
    if (lii > 0) {
      const Eigen::VectorXd col = lambda_.col(i);
      lambda_ -= col * col.transpose() / lii;
      eta_ -= col * (eta_[i] / lii);
    }
    lambda_.row(i).setZero();
    lambda_.col(i).setZero();
    eta_[i] = 0;
  }
  Eigen::MatrixXd m_pred = f_inv_t * lambda_ * f_inv_t.transpose();
  Eigen::VectorXd eta_pred = f_inv_t * eta_;
  if (nq > 0) {
    Eigen::MatrixXd mg(n, nq), gmg(nq, nq);
    for (int k = 0; k < nq; ++k) mg.col(k) = m_pred.col(noisy_[k]);
    for (int k = 0; k < nq; ++k)
      for (int l = 0; l < nq; ++l) gmg(k, l) = m_pred(noisy_[k], noisy_[l]);
    gmg.diagonal() += q_inv;
    const Eigen::LDLT<Eigen::MatrixXd> inner(gmg);
    const Eigen::MatrixXd gain = inner.solve(mg.transpose()).transpose();  // M G (GᵀMG + Q⁻¹)⁻¹
    Eigen::VectorXd g_eta(nq);
    for (int k = 0; k < nq; ++k) g_eta[k] = eta_pred[noisy_[k]];
    m_pred -= gain * mg.transpose();
    eta_pred -= gain * g_eta;
  }
  lambda_ = (0.5 * (m_pred + m_pred.transpose())).eval();
  eta_ = eta_pred;
}

void ConstantsFilter::Add(const ResidualBlock& b) {
  if (started_) {
    const double dt = std::max(b.t_s - last_t_, 0.0);
    if (dt > 0 && !states_.empty()) Predict(dt);
  }
  started_ = true;
  last_t_ = b.t_s;
  const auto u = unit_.head(nc_).asDiagonal();
  Eigen::MatrixXd hu = u * b.h.topLeftCorner(nc_, nc_) * u;
  Eigen::VectorXd gu = u * b.g.head(nc_);
  if (wander_sd_.maxCoeff() > 0) {
    // Marginalise the block's own wander w (it enters as δy does, w ~ N(0, D²)):
    // H −= H_·y D (I + D H_yy D)⁻¹ D H_y·, g −= H_·y D (I + D H_yy D)⁻¹ D g_y.
    const Eigen::Matrix3d d = wander_sd_.asDiagonal();
    const Eigen::MatrixXd h_y = hu.middleCols(3, 3) * d;  // H_·y D
    const Eigen::Matrix3d inner = Eigen::Matrix3d::Identity() + d * hu.block<3, 3>(3, 3) * d;
    const Eigen::LDLT<Eigen::Matrix3d> solve(inner);
    const Eigen::Vector3d dg = d * gu.segment<3>(3);
    gu -= h_y * solve.solve(dg);
    hu -= h_y * solve.solve(h_y.transpose());
  }
  // Λ += Mᵀ H M, η −= Mᵀ g: the minimum of ½ δᵀ H δ + gᵀ δ with δ = M x.
  lambda_.noalias() += m_.transpose() * hu * m_;
  eta_.noalias() -= m_.transpose() * gu;
}

ConstantsSolution ConstantsFilter::Solution() const {
  // The constants are determined by now (or the motion leaves some unobservable: floored).
  const Eigen::MatrixXd p = FlooredInverse(0.5 * (lambda_ + lambda_.transpose()));
  const Eigen::VectorXd x = p * eta_;
  ConstantsSolution out;
  out.delta = x.head(nc_).cwiseProduct(unit_.head(nc_));
  out.covariance = unit_.head(nc_).asDiagonal() * p.topLeftCorner(nc_, nc_) * unit_.head(nc_).asDiagonal();
  return out;
}

ConstantsSolution FilterConstants(std::span<const ResidualBlock> blocks, int nc, const InsErrorModel& model,
                                  double block_s) {
  ConstantsFilter filter(nc, model, block_s);
  for (const ResidualBlock& b : blocks) filter.Add(b);
  return filter.Solution();
}

InsErrorModel FitInsErrorModel(const ResidualBlocks& blocks, const Eigen::Vector3d& white_var_n,
                               std::array<AxisFit, 3>* fits) {
  InsErrorModel model = InsErrorModel::Auto();
  for (int a = 0; a < 3; ++a) {
    const std::vector<BlockMean> series = blocks.Series(a, white_var_n[a]);
    AxisFit fit = FitSlowError(series, /*schuler=*/a < 2);
    model.gm_sigma_rad[a] = fit.parameters.gm_sigma_rad;
    model.gm_tau_s[a] = fit.parameters.gm_tau_s;
    if (a < 2) model.schuler_amplitude_rad[a] = fit.parameters.schuler_amplitude_rad;
    if (fits != nullptr) (*fits)[a] = fit;
  }
  return model;
}

namespace {

// Blocks whose median residual (navigation frame, at the start) lies further from the flight's
// median than any INS's slow error goes: ten times the blocks' median distance from it (about 15
// σ of a Gaussian slow error), and at least five times the declared white level (some 25 σ of a
// block median of white noise alone, so that a flight with hardly any slow error flags nothing). A tracker that holds a wrong
// attitude for a while, or an INS off for a while, moves whole blocks; the fast gate, which looks
// inside each block, cannot see them, and the process would take them as INS error. The median
// and its distance break down only at half the blocks.
std::vector<bool> GrossBlocks(const EpochLog& epochs, const std::vector<uint32_t>& order, const PassSettings& s,
                              int64_t block_ns, const NoiseModel& declared) {
  std::vector<bool> out(epochs.size(), false);
  if (order.empty()) return out;
  struct Span {
    size_t begin, end;
    Eigen::Vector3d median_n;
  };
  std::vector<Span> spans;
  std::vector<double> column;
  std::vector<Eigen::Vector3d> e_n;
  const int64_t first_ns = epochs[order[0]].t_ns;
  for (size_t begin = 0; begin < order.size();) {
    const int64_t k = (epochs[order[begin]].t_ns - first_ns) / block_ns;
    size_t end = begin + 1;
    while (end < order.size() && (epochs[order[end]].t_ns - first_ns) / block_ns == k) ++end;
    e_n.clear();
    for (size_t j = begin; j < end; ++j) {
      Eigen::Matrix3d r_yb;
      const Eigen::Vector3d e = EpochResidual(epochs[order[j]], s.q_sg, s.q_nnp, s.dtau, &r_yb);
      e_n.push_back(r_yb * e);
    }
    Span span{begin, end, Eigen::Vector3d::Zero()};
    for (int a = 0; a < 3; ++a) {
      column.clear();
      for (const Eigen::Vector3d& v : e_n) column.push_back(v[a]);
      span.median_n[a] = Median(&column);
    }
    spans.push_back(span);
    begin = end;
  }
  if (spans.size() < 10) return out;
  Eigen::Vector3d center;
  for (int a = 0; a < 3; ++a) {
    column.clear();
    for (const Span& b : spans) column.push_back(b.median_n[a]);
    center[a] = Median(&column);
  }
  column.clear();
  for (const Span& b : spans) column.push_back((b.median_n - center).norm());
  const double typical = Median(&column);
  const double limit = std::max(10 * typical, 5 * declared.ins_euler_rad.norm());
  for (const Span& b : spans) {
    if ((b.median_n - center).norm() <= limit) continue;
    for (size_t j = b.begin; j < b.end; ++j) out[order[j]] = true;
  }
  return out;
}

}  // namespace

absl::StatusOr<Estimate> SolveWithInsErrorModel(const EpochLog& epochs, const EstimatorOptions& options,
                                                const Estimate& start, double dtau_start,
                                                std::vector<bool>* outliers) {
  if (epochs.empty()) return absl::FailedPreconditionError("no paired epochs to estimate from");
  const NoiseModel& declared = options.noise;
  const bool with_tau = options.estimate_time_offset;
  const int nc = with_tau ? 7 : 6;
  outliers->assign(epochs.size(), false);
  // In time order (the blocks and the filter need it), ties in the order given.
  std::vector<uint32_t> order(epochs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return epochs[a].t_ns < epochs[b].t_ns; });
  const double spacing_s =
      order.size() > 1 ? static_cast<double>(epochs[order.back()].t_ns - epochs[order.front()].t_ns) * 1e-9 /
                             static_cast<double>(order.size() - 1)
                       : 1;
  const int64_t block_ns = BlockLengthNs(spacing_s);

  PassSettings s{.q_sg = start.q_sg, .q_nnp = start.q_nnp, .dtau = dtau_start};
  s.white_euler_rad = declared.ins_euler_rad;
  s.gate = options.outlier_sigma.has_value();
  if (s.gate) s.gate2 = *options.outlier_sigma * *options.outlier_sigma;
  const std::vector<bool> gross = s.gate ? GrossBlocks(epochs, order, s, block_ns, declared) : std::vector<bool>();
  if (s.gate && std::count(gross.begin(), gross.end(), true) * 2 < static_cast<int64_t>(epochs.size())) {
    s.excluded = &gross;
  }
  // The gate and the white level, until the flagged set and the level settle.
  PassResult pass;
  bool rejected_all = false;
  // Each gating pass also builds the blocks of the epochs it keeps: the last one's serve the first
  // iteration below (the point has not moved; the white level by less than 2%).
  std::optional<ResidualBlocks> gated_blocks;
  for (int round = 0; round < 6; ++round) {
    gated_blocks.emplace(epochs[order[0]].t_ns, block_ns);
    pass = Pass(epochs, order, declared, s, block_ns, outliers, &*gated_blocks);
    if (2 * pass.flagged > static_cast<int64_t>(epochs.size())) {
      // Most epochs fail: not the tracker's outliers but data that do not fit the model or its
      // settings at all. The gate is dropped, as for white noise when every epoch fails it.
      outliers->assign(epochs.size(), false);
      rejected_all = true;
      s.gate = false;
      s.excluded = nullptr;
      gated_blocks.emplace(epochs[order[0]].t_ns, block_ns);
      pass = Pass(epochs, order, declared, s, block_ns, outliers, &*gated_blocks);
    }
    const Eigen::Vector3d previous = s.white_euler_rad;
    if (pass.white_fitted) s.white_euler_rad = pass.white_euler_rad;
    const double moved = (s.white_euler_rad - previous).cwiseAbs().cwiseQuotient(previous).maxCoeff();
    if (!s.gate || (!pass.changed && moved < 0.02)) break;
  }
  const double fast_chi2 = pass.fast_chi2;
  const int64_t fast_dof = pass.fast_dof;
  s.gate = false;

  Estimate est = start;
  InsErrorFit fit;
  fit.requested = options.ins_error_model;
  fit.white_euler_rad = s.white_euler_rad;
  fit.declared_white_euler_rad = declared.ins_euler_rad;
  fit.block_s = static_cast<double>(block_ns) * 1e-9;
  InsErrorModel model = options.ins_error_model;
  ConstantsSolution solution;
  Eigen::Matrix<double, 6, 6> white_information = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Vector3d mean_n = Eigen::Vector3d::Zero();
  double dtau = dtau_start;
  for (int it = 0; it < 5; ++it) {
    ResidualBlocks blocks(epochs[order[0]].t_ns, block_ns);
    if (it == 0) {
      blocks = std::move(*gated_blocks);
    } else {
      s.q_sg = est.q_sg, s.q_nnp = est.q_nnp, s.dtau = dtau;
      Pass(epochs, order, declared, s, block_ns, outliers, &blocks);
    }
    const Eigen::Vector3d white_var_n = blocks.WithinBlockVariance();
    if (options.ins_error_model.kind == InsErrorModelKind::kAuto) {
      model = FitInsErrorModel(blocks, white_var_n, &fit.axes);
      if (!model.HasProcess()) {
        // White noise only: the caller takes the white MLE, so iterating here is wasted.
        model.kind = InsErrorModelKind::kNone;
        fit.used = model;
        est.ins_error = fit;
        return est;
      }
    }
    solution = FilterConstants(blocks.blocks(), nc, model, fit.block_s);
    est.q_sg = (est.q_sg * ExpSo3(solution.delta.segment<3>(0))).normalized();
    est.q_nnp = (ExpSo3(solution.delta.segment<3>(3)) * est.q_nnp).normalized();
    if (with_tau) dtau += solution.delta[6];
    est.iterations++;
    // The slow part of the fit: the block means whitened by the process, at this point.
    fit.slow_chi2 = 0;
    fit.slow_dof = 0;
    for (int a = 0; a < 3; ++a) {
      const SlowErrorParameters p{model.gm_sigma_rad[a], model.gm_tau_s[a],
                                  a < 2 ? model.schuler_amplitude_rad[a] : 0.0};
      double chi2 = 0;
      long dof = 0;
      SlowErrorLogLikelihood(blocks.Series(a, white_var_n[a], blocks.blocks().size()), p, &chi2, &dof);
      fit.slow_chi2 += chi2;
      fit.slow_dof += dof;
    }
    fit.blocks = static_cast<int64_t>(blocks.blocks().size());
    white_information.setZero();
    Eigen::Vector3d sum_n = Eigen::Vector3d::Zero();
    int64_t count = 0;
    for (const ResidualBlock& b : blocks.blocks()) {
      white_information += b.h.topLeftCorner<6, 6>();
      sum_n += b.sum_n;
      count += b.count;
    }
    // The navigation-frame residual's mean at the new point: e_n moves by δy.
    mean_n = sum_n / static_cast<double>(std::max<int64_t>(count, 1)) + solution.delta.segment<3>(3);
    if (solution.delta.head(6).norm() < 1e-10 && (!with_tau || std::abs(solution.delta[6]) < 1e-9)) break;
  }
  fit.used = model;
  fit.fast_chi2 = fast_chi2;
  fit.fast_dof = fast_dof;
  if (options.ins_error_model.kind == InsErrorModelKind::kAuto) {
    for (const AxisFit& a : fit.axes) fit.slow_dof -= a.significant ? (&a == &fit.axes[2] ? 2 : 3) : 0;
  }
  est.outliers = std::count(outliers->begin(), outliers->end(), true);
  est.epochs_used = static_cast<int64_t>(epochs.size()) - est.outliers;
  est.past_gate = est.outliers;
  est.gate_rejected_all = rejected_all;
  est.time_offset_s = options.pairing_time_offset_s + dtau;
  est.time_offset_estimated = with_tau;
  est.chi2 = fit.fast_chi2 + fit.slow_chi2;
  est.dof = fit.fast_dof + fit.slow_dof - nc;
  // Y₀ is the misalignment's mean over the flight: the filter's constant shares ψ's level with the
  // process (a Gauss–Markov process of long τ holds much of it), so the level left in the
  // residuals is moved into Y₀, and the error after compensation is ψ − ψ̄.
  if (model.HasProcess()) est.q_nnp = (ExpSo3(-mean_n) * est.q_nnp).normalized();
  FillUncertainty(solution.covariance, &est);
  est.geometry_covariance = FlooredInverse(white_information);
  est.observability = ClassifyObservability(est.geometry_covariance, &est.sigma_ratio, &est.sigma_worst_rad);
  est.ins_error = fit;
  return est;
}

void RunningCorrelatedEstimate::Rebuild(const EpochLog& epochs, const Eigen::Quaterniond& q_sg,
                                        const Eigen::Quaterniond& q_nnp) {
  if (epochs.empty()) return;
  const NoiseModel& declared = options_.noise;
  x_ = q_sg;
  y_ = q_nnp;
  s_in_g_ = IhdstCovarianceInG(q_sg, declared);
  if (!built()) white_ = declared.ins_euler_rad;
  std::vector<uint32_t> order(epochs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return epochs[a].t_ns < epochs[b].t_ns; });
  first_ns_ = epochs[order.front()].t_ns;
  block_ns_ = BlockLengthNs(order.size() > 1 ? static_cast<double>(epochs[order.back()].t_ns - first_ns_) * 1e-9 /
                                                   static_cast<double>(order.size() - 1)
                                             : 1);
  std::vector<bool> none(epochs.size(), false);
  ResidualBlocks blocks(first_ns_, block_ns_);
  PassSettings settings{.q_sg = q_sg, .q_nnp = q_nnp, .white_euler_rad = white_};
  const PassResult pass = Pass(epochs, order, declared, settings, block_ns_, &none, &blocks);
  if (pass.white_fitted) white_ = pass.white_euler_rad;
  white_var_n_ = blocks.WithinBlockVariance();
  fit_ = InsErrorFit{.requested = options_.ins_error_model};
  model_ = options_.ins_error_model;
  if (model_.kind == InsErrorModelKind::kAuto) {
    model_ = FitInsErrorModel(blocks, white_var_n_, &fit_.axes);
    if (!model_.HasProcess()) model_.kind = InsErrorModelKind::kNone;
  }
  fit_.used = model_;
  fit_.declared_white_euler_rad = declared.ins_euler_rad;
  fit_.block_s = static_cast<double>(block_ns_) * 1e-9;
  filter_.emplace(6, model_, fit_.block_s);
  white_information_.setZero();
  for (int a = 0; a < 3; ++a) {
    slow_[a].emplace(SlowErrorParameters{model_.gm_sigma_rad[a], model_.gm_tau_s[a],
                                         a < 2 ? model_.schuler_amplitude_rad[a] : 0.0});
  }
  sum_n_.setZero();
  count_ = 0;
  for (const ResidualBlock& b : blocks.blocks()) {
    filter_->Add(b);
    white_information_ += b.h.topLeftCorner<6, 6>();
    sum_n_ += b.sum_n;
    count_ += b.count;
    for (int a = 0; a < 3; ++a) slow_[a]->Add({b.t_s, b.sum_n[a] / b.count, white_var_n_[a] / b.count});
  }
  fast_chi2_ = pass.fast_chi2;
  fast_dof_ = pass.fast_dof;
  closed_ = closed_at_rebuild_ = blocks.blocks().size();
  // Later epochs of the last block start a block of their own: the filter takes two blocks at one
  // time as well as one.
  open_ = ResidualBlock();
  open_items_.clear();
  current_block_ = -1;
}

void RunningCorrelatedEstimate::Add(std::span<const EstimationEpoch> batch) {
  if (!built()) return;
  for (const EstimationEpoch& ep : batch) {
    const int64_t k = (ep.t_ns - first_ns_) / block_ns_;
    if (k != current_block_) {
      CloseBlock();
      current_block_ = k;
    }
    Eigen::Matrix3d r_yb;
    const Eigen::Vector3d e = EpochResidual(ep, x_, y_, 0, &r_yb);
    const Eigen::Matrix3d sigma = s_in_g_ + InsWhiteCovariance(EulerRateMatrix(ep.q_npg), white_);
    open_.Add(static_cast<double>(ep.t_ns - first_ns_) * 1e-9, e, r_yb, sigma.inverse(), ep.rate_g.cast<double>());
    open_items_.push_back({r_yb * e, r_yb, s_in_g_ + ep.ins_averaging * EpochInsCovariance(ep)});
  }
}

void RunningCorrelatedEstimate::CloseBlock() {
  if (open_.count == 0) return;
  const int n = open_.count;
  if (n > 1) {
    Eigen::Vector3d median = Eigen::Vector3d::Zero();
    std::vector<double> column;
    for (int a = 0; a < 3; ++a) {
      column.clear();
      for (const Item& it : open_items_) column.push_back(it.e_n[a]);
      median[a] = Median(&column);
    }
    const double share = MedianRemovedShare(n);
    for (const Item& it : open_items_) {
      const Eigen::Vector3d fast_g = it.r_yb.transpose() * (it.e_n - median);
      fast_chi2_ += fast_g.dot((share * it.declared).ldlt().solve(fast_g));
    }
    fast_dof_ += 3 * (n - 1);
  }
  filter_->Add(open_);
  white_information_ += open_.h.topLeftCorner<6, 6>();
  sum_n_ += open_.sum_n;
  count_ += open_.count;
  for (int a = 0; a < 3; ++a) slow_[a]->Add({open_.t_s, open_.sum_n[a] / n, white_var_n_[a] / n});
  ++closed_;
  open_ = ResidualBlock();
  open_items_.clear();
}

bool RunningCorrelatedEstimate::RebuildDue() const {
  if (!built()) return true;
  if (closed_ >= 2 * std::max<size_t>(closed_at_rebuild_, 1)) return true;
  return filter_->Solution().delta.head(6).norm() > 1e-5;
}

Estimate RunningCorrelatedEstimate::Current(int64_t epochs) const {
  Estimate est;
  const ConstantsSolution solution = filter_->Solution();
  est.q_sg = (x_ * ExpSo3(solution.delta.segment<3>(0))).normalized();
  est.q_nnp = (ExpSo3(solution.delta.segment<3>(3)) * y_).normalized();
  if (model_.HasProcess() && count_ > 0) {
    // Y₀ as the flight's mean misalignment so far (see SolveWithInsErrorModel).
    const Eigen::Vector3d mean_n = sum_n_ / static_cast<double>(count_) + solution.delta.segment<3>(3);
    est.q_nnp = (ExpSo3(-mean_n) * est.q_nnp).normalized();
  }
  est.time_offset_s = options_.pairing_time_offset_s;
  est.epochs_used = epochs;
  FillUncertainty(solution.covariance, &est);
  est.geometry_covariance = FlooredInverse(white_information_);
  est.observability = ClassifyObservability(est.geometry_covariance, &est.sigma_ratio, &est.sigma_worst_rad);
  InsErrorFit fit = fit_;
  fit.white_euler_rad = white_;
  fit.fast_chi2 = fast_chi2_;
  fit.fast_dof = fast_dof_;
  fit.slow_chi2 = 0;
  fit.slow_dof = 0;
  for (const auto& f : slow_) {
    fit.slow_chi2 += f->chi2();
    fit.slow_dof += f->count();
  }
  fit.blocks = static_cast<int64_t>(closed_);
  est.chi2 = fit.fast_chi2 + fit.slow_chi2;
  est.dof = fit.fast_dof + fit.slow_dof - 6;
  est.ins_error = fit;
  return est;
}

}  // namespace starref
