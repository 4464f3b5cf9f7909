// ins_error_fit.h — the INS's slow error on one navigation axis, fitted by maximum likelihood to a
// series of block means (design §6, "The INS's slow error").
//
// The series z_k (the mean residual of the epochs of block k, rad, at t_k) is modelled as
//   z_k = c + m_k + s_k + w_k,
// c an unknown constant (Y's constant part), m a first-order Gauss–Markov process (σ, τ), s a
// Schuler oscillation a·sin(ω t + φ) of random phase (tilt axes only) and w_k white with the known
// variance v_k of the block mean. The likelihood comes from a four-state Kalman filter (c diffuse,
// its first innovation left out); the parameters maximise it within the plausible bounds of
// ins_error_model.h (Nelder–Mead over ln σ, ln τ, ln a), and their σ come from the curvature of
// the log-likelihood there. The white-only model (σ = a = 0) is the null hypothesis: the slow
// process is kept only when the likelihood ratio says it is there.
#ifndef STARREF_CORE_INS_ERROR_FIT_H_
#define STARREF_CORE_INS_ERROR_FIT_H_

#include <functional>
#include <span>

#include "Eigen/Core"

namespace starref {

struct BlockMean {
  double t_s = 0;      // block centre, s from the first block
  double z_rad = 0;    // the mean
  double var_rad2 = 0; // the white variance of the mean
};

struct SlowErrorParameters {
  double gm_sigma_rad = 0;
  double gm_tau_s = 600;
  double schuler_amplitude_rad = 0;
};

struct AxisFit {
  SlowErrorParameters parameters;
  // σ of each parameter (NaN where the likelihood does not determine it: a flat direction, or a
  // parameter fixed at 0).
  double gm_sigma_sigma_rad, gm_tau_sigma_s, schuler_amplitude_sigma_rad;
  double log_likelihood = 0, white_log_likelihood = 0;
  bool significant = false;  // the slow process is there (likelihood ratio above kSlowErrorLikelihoodRatio)
  // Where the fit stopped at a bound: σ or a at its upper bound, τ at its lower bound.
  bool sigma_at_bound = false, tau_at_bound = false, schuler_at_bound = false;
};

// 2 Δln L that keeps the slow process: the 0.1% point of χ² with 3 degrees of freedom.
inline constexpr double kSlowErrorLikelihoodRatio = 16.27;

// The model's Kalman filter over a series, one mean at a time: its log-likelihood so far and the
// means whitened by it (Σ ν²/S over `count` innovations; the first, which the diffuse constant
// absorbs, left out).
class SlowErrorFilter {
 public:
  explicit SlowErrorFilter(const SlowErrorParameters& p);
  void Add(const BlockMean& mean);
  double log_likelihood() const { return ll_; }
  double chi2() const { return chi2_; }
  long count() const { return count_; }

 private:
  double sigma_, a_, tau_;  // arcsec, arcsec, s
  Eigen::Vector4d x_;
  Eigen::Matrix4d cov_;
  double last_t_ = 0;
  bool started_ = false;
  double ll_ = 0, chi2_ = 0;
  long count_ = 0;
};

// The log-likelihood of the series under these parameters; `chi2` (optional) receives the sum of
// the squared innovations over their variances (the series whitened by the model), `dof` their
// number.
double SlowErrorLogLikelihood(std::span<const BlockMean> series, const SlowErrorParameters& p, double* chi2 = nullptr,
                              long* dof = nullptr);

// Fits one axis; `schuler` allows the Schuler term (the tilt axes).
AxisFit FitSlowError(std::span<const BlockMean> series, bool schuler);

}  // namespace starref

#endif  // STARREF_CORE_INS_ERROR_FIT_H_
