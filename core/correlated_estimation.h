// correlated_estimation.h — the decoupling estimate under an INS error with time correlation
// (design §6, docs/method.md "The INS's slow error").
//
// The model: A_i X = Exp(ψ(t_i)) Y₀ B_i. X and Y₀ are constant; ψ(t), the INS's slow error as a
// navigation-frame misalignment, is the process of an InsErrorModel (a Gauss–Markov process per
// axis, a Schuler oscillation on the tilt axes); white noise on the INS's Euler angles and the
// tracker's own noise come on top. The estimate is generalised least squares with that process's
// covariance, computed by a Kalman filter whose state is (δx, δy₀[, δτ], the process states),
// run over the flight's epochs in blocks of about a second: within a block ψ barely moves (its
// change over a second is a few per cent of its σ for τ ≥ 30 s), so each block enters the filter
// as its normal equations, and the filter costs O(blocks). X and Y₀ are constants, so the filter's
// last estimate of them is already the smoothed one, and its covariance their σ.
//
// The outlier gate tests the tracker's consistency only: each epoch's residual less the median of
// its block (in the navigation frame, where ψ is the same for the whole block), against the white
// noise of both sensors. The INS's slow error never fails it. The white level of the INS is fitted
// from the same fast residuals; with `auto`, the process is fitted from the block means
// (ins_error_fit.h) and iterated with the estimate.
#ifndef STARREF_CORE_CORRELATED_ESTIMATION_H_
#define STARREF_CORE_CORRELATED_ESTIMATION_H_

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/estimation.h"
#include "core/ins_error_fit.h"
#include "core/ins_error_model.h"

namespace starref {

// One block's normal equations in the constants (δx, δy₀[, δτ]) at the linearisation point, and
// the sums of its epochs' navigation-frame residuals e_n = C(Y B)·e (for the fit of the process).
struct ResidualBlock {
  double t_s = 0;  // the mean time of its epochs, s after the first block's start
  int count = 0;
  Eigen::Matrix<double, 7, 7> h = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> g = Eigen::Matrix<double, 7, 1>::Zero();
  Eigen::Vector3d sum_n = Eigen::Vector3d::Zero(), sum_sq_n = Eigen::Vector3d::Zero();  // rad, rad²
  double sum_t_s = 0;
  // One epoch's terms: its residual e (g frame), C(Y B), weight W = Σ⁻¹, body rate (for δτ), and
  // time epoch_t_s after the first block's start.
  void Add(double epoch_t_s, const Eigen::Vector3d& e, const Eigen::Matrix3d& r_yb, const Eigen::Matrix3d& w,
           const Eigen::Vector3d& rate_g);
};

// Blocks of `block_ns` each, filled in time order.
class ResidualBlocks {
 public:
  ResidualBlocks(int64_t first_ns, int64_t block_ns) : first_ns_(first_ns), block_ns_(block_ns) {}
  // One epoch's residual e (g frame), C(Y B), weight W = Σ⁻¹ and body rate (for δτ).
  void Add(int64_t t_ns, const Eigen::Vector3d& e, const Eigen::Matrix3d& r_yb, const Eigen::Matrix3d& w,
           const Eigen::Vector3d& rate_g);
  std::span<const ResidualBlock> blocks() const { return blocks_; }
  // The within-block variance of e_n per navigation axis, pooled over the blocks (rad²).
  Eigen::Vector3d WithinBlockVariance() const;
  // Axis `axis`'s block means with the white variance `white_var_rad2` / count, merged in
  // consecutive pairs until at most `max_points` remain.
  std::vector<BlockMean> Series(int axis, double white_var_rad2, size_t max_points = 2000) const;
  int64_t block_ns() const { return block_ns_; }

 private:
  int64_t first_ns_, block_ns_;
  int64_t current_ = -1;
  std::vector<ResidualBlock> blocks_;
};

// The filter's answer for the constants: their step from the linearisation point (δx, δy₀[, δτ],
// rad and s) and covariance.
struct ConstantsSolution {
  Eigen::VectorXd delta;
  Eigen::MatrixXd covariance;
};
// The filter, one block at a time: its state is (δx, δy₀[, δτ], the process states of `model`),
// in information form so that the constants start with no information at all.
class ConstantsFilter {
 public:
  // `block_s`: the blocks' length, over which the process moves; the filter's state is ψ at a
  // block's mean time, and each block's mean sees ψ's wander about it as a noise of its own
  // (Brownian at that scale: variance 2σ²/τ · block_s / 12 per axis).
  ConstantsFilter(int n_constants, const InsErrorModel& model, double block_s = 0);
  void Add(const ResidualBlock& block);
  ConstantsSolution Solution() const;  // O(states³)

 private:
  void Predict(double dt_s);
  struct State {
    int axis;
    enum { kGaussMarkov, kSchulerSin, kSchulerCos } kind;
  };
  int nc_;
  InsErrorModel model_;
  std::vector<State> states_;
  std::vector<int> noisy_;  // the Gauss–Markov states: the only ones driven by noise
  Eigen::VectorXd unit_;    // rad (or s) per filter unit, per state
  Eigen::MatrixXd m_;       // the state to (δx, δy[, δτ]) of a block
  Eigen::MatrixXd lambda_;
  Eigen::VectorXd eta_;
  Eigen::Vector3d wander_sd_ = Eigen::Vector3d::Zero();  // √ of that noise per axis, filter units
  double last_t_ = 0;
  bool started_ = false;
};

// Runs the filter over the blocks with `n_constants` = 6 or 7 and the process of `model`.
ConstantsSolution FilterConstants(std::span<const ResidualBlock> blocks, int n_constants, const InsErrorModel& model,
                                  double block_s = 0);

// Fits the process per axis to the blocks (auto), with the white variance of e_n per axis.
InsErrorModel FitInsErrorModel(const ResidualBlocks& blocks, const Eigen::Vector3d& white_var_n,
                               std::array<AxisFit, 3>* fits);

// The block length for epochs `spacing_s` apart: 1 s, or 8 epochs when they are sparser.
int64_t BlockLengthNs(double spacing_s);

// From a white-noise MLE `start` (at time offset `dtau` from the pairing) over the epochs not
// flagged: flags outliers by the fast gate, fits the white level and (auto) the process, and
// iterates the filtered estimate. `outliers` is resized to the epochs and overwritten.
absl::StatusOr<Estimate> SolveWithInsErrorModel(const EpochLog& epochs, const EstimatorOptions& options,
                                                const Estimate& start, double dtau, std::vector<bool>* outliers);

// The running estimate under a correlated model, for live sessions. Each epoch's terms go into its
// block at arrival, at the linearisation point of the last rebuild, and each completed block into
// the filter: O(1) an epoch. A rebuild — the blocks again from every stored epoch at the latest
// estimate, the white level and (auto) the process fitted again — happens when the blocks have
// doubled in number since the last, or the estimate has moved more than 2″ from its point:
// amortised O(1) an epoch. Like every running estimate it rejects no outliers; its fit is the
// fast residuals under the declared white noise and the block means whitened by the model.
class RunningCorrelatedEstimate {
 public:
  explicit RunningCorrelatedEstimate(const EstimatorOptions& options) : options_(options) {}
  void Rebuild(const EpochLog& epochs, const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp);
  // Epochs after those the last Rebuild or Add saw.
  void Add(std::span<const EstimationEpoch> batch);
  bool built() const { return filter_.has_value(); }
  bool RebuildDue() const;
  // The estimate over the completed blocks.
  Estimate Current(int64_t epochs) const;

 private:
  struct Item {
    Eigen::Vector3d e_n;
    Eigen::Matrix3d r_yb;
    Eigen::Matrix3d declared;  // the declared white covariance of the residual, g
  };
  void CloseBlock();
  EstimatorOptions options_;
  Eigen::Quaterniond x_ = Eigen::Quaterniond::Identity(), y_ = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d s_in_g_ = Eigen::Matrix3d::Zero();
  Eigen::Vector3d white_ = Eigen::Vector3d::Zero(), white_var_n_ = Eigen::Vector3d::Zero();
  InsErrorModel model_;
  InsErrorFit fit_;
  std::optional<ConstantsFilter> filter_;
  std::array<std::optional<SlowErrorFilter>, 3> slow_;
  int64_t first_ns_ = 0, block_ns_ = 1'000'000'000, current_block_ = -1;
  ResidualBlock open_;
  std::vector<Item> open_items_;
  size_t closed_ = 0, closed_at_rebuild_ = 0;
  Eigen::Matrix<double, 6, 6> white_information_ = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Vector3d sum_n_ = Eigen::Vector3d::Zero();  // of the filtered blocks' e_n, rad
  int64_t count_ = 0;
  double fast_chi2_ = 0;
  int64_t fast_dof_ = 0;
};

}  // namespace starref

#endif  // STARREF_CORE_CORRELATED_ESTIMATION_H_
