#include "core/estimation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Eigenvalues"
#include "Eigen/SVD"
#include "absl/strings/str_format.h"
#include "core/correlated_estimation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

using Matrix9d = Eigen::Matrix<double, 9, 9>;
using Vector9d = Eigen::Matrix<double, 9, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

Eigen::Vector4d Coeffs(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }
Eigen::Quaterniond FromCoeffs(const Eigen::Vector4d& v) {
  return Eigen::Quaterniond(v[0], v[1], v[2], v[3]).normalized();
}


// The nearest rotation to a 3×3 matrix (SVD with the determinant forced to +1).
Eigen::Matrix3d ProjectToRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

// The sign s_i that puts q_A ⊗ q_X and q_Y ⊗ q_B on the same side.
double EpochSign(const EstimationEpoch& e, const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp) {
  return (e.q_ns * q_sg).coeffs().dot((q_nnp * e.q_npg).coeffs()) < 0 ? -1.0 : 1.0;
}

// The residual rotation vector of one epoch, g frame, and the quantities its Jacobian needs.
struct EpochTerms {
  Eigen::Vector3d e;
  Eigen::Matrix3d r_yb;  // C of q_nnp ⊗ q_npg(τ)
};

EpochTerms Terms(const EstimationEpoch& ep, const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp,
                 double dtau) {
  Eigen::Quaterniond q_npg = ep.q_npg;
  if (dtau != 0) q_npg = q_npg * ExpSo3(-ep.rate_g.cast<double>() * dtau);
  const Eigen::Quaterniond yb = q_nnp * q_npg;
  return {LogSo3((ep.q_ns * q_sg).conjugate() * yb), yb.toRotationMatrix()};
}

// Accumulates H = Σ Jᵀ W J and g = Σ Jᵀ W e over the selected epochs (the MLE's normal equations;
// with unit weights, the CLS's). n = 6 or 7 (with τ).
struct NormalEquations {
  Eigen::MatrixXd h;
  Eigen::VectorXd g;
  double cost = 0;
  int64_t gated = 0;
  double fit_cost = 0;
};

// The sums of Accumulate, in fixed-size blocks.
struct NormalSums {
  Eigen::Matrix3d hxx = Eigen::Matrix3d::Zero(), hxy = Eigen::Matrix3d::Zero(), hyy = Eigen::Matrix3d::Zero();
  Eigen::Vector3d hxt = Eigen::Vector3d::Zero(), hyt = Eigen::Vector3d::Zero();
  Eigen::Vector3d gx = Eigen::Vector3d::Zero(), gy = Eigen::Vector3d::Zero();
  double htt = 0, gt = 0, cost = 0;
  int64_t gated = 0;  // epochs whose eᵀ W e exceeds gate2 (with residuals)
  double gate2 = std::numeric_limits<double>::infinity();
  bool fit = false;  // also the fit statistic (with residuals)
  double fit_cost = 0;
};

// One epoch's terms into the sums; s_in_g is the IHDST covariance in g at q_sg.
void AddEpochTerms(const EstimationEpoch& ep, const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp,
                   double dtau, const Eigen::Matrix3d& s_in_g, bool with_tau, bool unit_weights, bool residuals,
                   NormalSums* sums) {
  NormalSums& n = *sums;
  const EpochTerms t = Terms(ep, q_sg, q_nnp, dtau);
  const Eigen::Matrix3d w = unit_weights ? Eigen::Matrix3d::Identity() : (s_in_g + EpochInsCovariance(ep)).inverse().eval();
  // J = [−I, R_ybᵀ, −ω]
  const Eigen::Matrix3d w_ryb = w * t.r_yb.transpose();  // W R_ybᵀ
  n.hxx += w;
  n.hxy -= w_ryb;
  n.hyy += t.r_yb * w_ryb;
  if (residuals) {
    const Eigen::Vector3d we = w * t.e;
    n.gx -= we;
    n.gy += t.r_yb * we;
    const double d2 = t.e.dot(we);
    n.cost += d2;
    n.gated += d2 > n.gate2;
    if (n.fit) {
      n.fit_cost += ep.ins_averaging == 1 || unit_weights
                        ? d2
                        : t.e.dot((s_in_g + ep.ins_averaging * EpochInsCovariance(ep)).inverse() * t.e);
    }
    if (with_tau) n.gt -= ep.rate_g.cast<double>().dot(we);
  }
  if (with_tau) {
    const Eigen::Vector3d rate = ep.rate_g.cast<double>();
    const Eigen::Vector3d ww = w * rate;
    n.hxt += ww;
    n.hyt -= t.r_yb * ww;
    n.htt += rate.dot(ww);
  }
}


// Adds the 6×6 blocks of the sums (no time offset) to h and g.
void AddSums(const NormalSums& n, Eigen::MatrixXd* h, Eigen::VectorXd* g) {
  h->block<3, 3>(0, 0) += n.hxx;
  h->block<3, 3>(0, 3) += n.hxy;
  h->block<3, 3>(3, 0) += n.hxy.transpose();
  h->block<3, 3>(3, 3) += n.hyy;
  g->segment<3>(0) += n.gx;
  g->segment<3>(3) += n.gy;
}

// What a pass over the epochs sums besides the normal equations.
struct AccumulateOptions {
  bool with_tau = false;                                   // the time offset's row and column (7×7)
  bool unit_weights = false;                               // W = I (the CLS's information), not the noise model's
  bool residuals = false;                                  // the cost, and the count past the gate
  double gate2 = std::numeric_limits<double>::infinity();  // squared Mahalanobis gate of the count
  bool fit = false;                                        // the fit statistic χ² (design §6)
};

// Over a span or the estimator's EpochLog.
template <typename Epochs>
NormalEquations Accumulate(const Epochs& epochs, const std::vector<bool>* skip, const Eigen::Quaterniond& q_sg,
                           const Eigen::Quaterniond& q_nnp, double dtau, const NoiseModel& noise,
                           const AccumulateOptions& what) {
  const bool with_tau = what.with_tau, unit_weights = what.unit_weights, residuals = what.residuals;
  const double gate2 = what.gate2;
  const bool fit = what.fit;
  const int n = with_tau ? 7 : 6;
  NormalEquations ne{Eigen::MatrixXd::Zero(n, n), Eigen::VectorXd::Zero(n), 0};
  const Eigen::Matrix3d s_in_g = IhdstCovarianceInG(q_sg, noise);
  NormalSums sums;
  sums.gate2 = gate2;
  sums.fit = fit;
  for (size_t i = 0; i < epochs.size(); ++i) {
    if (skip != nullptr && (*skip)[i]) continue;
    AddEpochTerms(epochs[i], q_sg, q_nnp, dtau, s_in_g, with_tau, unit_weights, residuals, &sums);
  }
  AddSums(sums, &ne.h, &ne.g);
  ne.cost = sums.cost;
  ne.gated = sums.gated;
  ne.fit_cost = sums.fit_cost;
  if (with_tau) {
    ne.h.block<3, 1>(0, 6) = sums.hxt;
    ne.h.block<1, 3>(6, 0) = sums.hxt.transpose();
    ne.h.block<3, 1>(3, 6) = sums.hyt;
    ne.h.block<1, 3>(6, 3) = sums.hyt.transpose();
    ne.h(6, 6) = sums.htt;
    ne.g[6] = sums.gt;
  }
  return ne;
}


// Minimum-norm Gauss–Newton step: directions with eigenvalue below 1e-12 of the largest stay put.
Eigen::VectorXd MinimumNormStep(const Eigen::MatrixXd& h, const Eigen::VectorXd& g) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
  const double top = std::max(eig.eigenvalues().maxCoeff(), 1e-300);
  Eigen::VectorXd coef = eig.eigenvectors().transpose() * (-g);
  for (int i = 0; i < coef.size(); ++i) {
    const double l = eig.eigenvalues()[i];
    coef[i] = l > 1e-12 * top ? coef[i] / l : 0.0;
  }
  return eig.eigenvectors() * coef;
}

// σ of the Euler angles of q ⊗ Exp(δ) (right) or Exp(δ) ⊗ q (left) for a δ covariance.
Eigen::Vector3d EulerSigma(const Eigen::Quaterniond& q, const Eigen::Matrix3d& cov, bool right) {
  constexpr double h = 1e-6;
  Eigen::Matrix3d j;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d d = Eigen::Vector3d::Unit(k) * h;
    const Eigen::Quaterniond plus = right ? q * ExpSo3(d) : ExpSo3(d) * q;
    const Eigen::Quaterniond minus = right ? q * ExpSo3(-d) : ExpSo3(-d) * q;
    const EulerZyx a = EulerFromQuaternion(plus), b = EulerFromQuaternion(minus);
    j.col(k) = Eigen::Vector3d(WrapPi(a.roll - b.roll), WrapPi(a.pitch - b.pitch), WrapPi(a.yaw - b.yaw)) / (2 * h);
  }
  const Eigen::Matrix3d c = j * cov * j.transpose();
  return c.diagonal().cwiseMax(0).cwiseSqrt().cwiseMin(kPi);
}

}  // namespace

Eigen::Matrix3d IhdstCovarianceInG(const Eigen::Quaterniond& q_sg, const NoiseModel& noise) {
  const Eigen::Matrix3d r_x = q_sg.toRotationMatrix();
  return r_x.transpose() * noise.IhdstCovariance() * r_x;
}

Eigen::MatrixXd FlooredInverse(const Eigen::MatrixXd& h) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
  const double top = std::max(eig.eigenvalues().maxCoeff(), 1e-300);
  Eigen::VectorXd inv = eig.eigenvalues().unaryExpr([&](double l) { return 1.0 / std::max(l, 1e-15 * top); });
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

void FillUncertainty(const Eigen::MatrixXd& covariance, Estimate* est) {
  est->covariance = covariance;
  est->x_euler_sigma_rad = EulerSigma(est->q_sg, covariance.block<3, 3>(0, 0), /*right=*/true);
  est->y_euler_sigma_rad = EulerSigma(est->q_nnp, covariance.block<3, 3>(3, 3), /*right=*/false);
  est->time_offset_sigma_s = covariance.rows() > 6 ? std::sqrt(std::max(covariance(6, 6), 0.0)) : 0.0;
  const Matrix6d p6 = covariance.block<6, 6>(0, 0);
  est->observability = ClassifyObservability(p6, &est->sigma_ratio, &est->sigma_worst_rad);
}

Eigen::Matrix3d EpochInsCovariance(const EstimationEpoch& e) {
  const auto& c = e.ins_cov;
  Eigen::Matrix3d m;
  m << c[0], c[3], c[4], c[3], c[1], c[5], c[4], c[5], c[2];  // float → double
  return m;
}

Eigen::Vector3d EpochResidual(const EstimationEpoch& epoch, const Eigen::Quaterniond& q_sg,
                              const Eigen::Quaterniond& q_nnp, double dtau, Eigen::Matrix3d* r_yb) {
  const EpochTerms t = Terms(epoch, q_sg, q_nnp, dtau);
  *r_yb = t.r_yb;
  return t.e;
}

absl::StatusOr<EstimationMethod> ParseEstimationMethod(absl::string_view name) {
  if (name == "mle") return EstimationMethod::kMle;
  if (name == "cls") return EstimationMethod::kCls;
  return absl::InvalidArgumentError(absl::StrFormat("method = \"%s\"; must be mle or cls", name));
}

absl::string_view ObservabilityName(Observability o) {
  switch (o) {
    case Observability::kOk: return "OBSERVABILITY_OK";
    case Observability::kWeak: return "OBSERVABILITY_WEAK";
    case Observability::kNotObservable: return "OBSERVABILITY_NOT_OBSERVABLE";
  }
  return "OBSERVABILITY_UNSPECIFIED";
}

EstimationEpoch MakeEstimationEpoch(int64_t t_ns, const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                                    const Eigen::Vector3d& rate_g, const NoiseModel& noise, double ins_fraction) {
  const EulerZyx e = EulerFromQuaternion(q_npg);
  const Eigen::Matrix3d c = noise.InsCovariance(e.roll, e.pitch);
  const auto f = [](double v) { return static_cast<float>(v); };
  return {q_ns,
          q_npg,
          t_ns,
          rate_g.cast<float>(),
          {f(c(0, 0)), f(c(1, 1)), f(c(2, 2)), f(c(0, 1)), f(c(0, 2)), f(c(1, 2))},
          f((1 - ins_fraction) * (1 - ins_fraction) + ins_fraction * ins_fraction)};
}

Eigen::Matrix4d LeftMultiplication(const Eigen::Quaterniond& p) {
  Eigen::Matrix4d l;
  l << p.w(), -p.x(), -p.y(), -p.z(),  //
      p.x(), p.w(), -p.z(), p.y(),     //
      p.y(), p.z(), p.w(), -p.x(),     //
      p.z(), -p.y(), p.x(), p.w();
  return l;
}

Eigen::Matrix4d RightMultiplication(const Eigen::Quaterniond& q) {
  Eigen::Matrix4d r;
  r << q.w(), -q.x(), -q.y(), -q.z(),  //
      q.x(), q.w(), q.z(), -q.y(),     //
      q.y(), -q.z(), q.w(), q.x(),     //
      q.z(), q.y(), -q.x(), q.w();
  return r;
}

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> SignFreeEstimate(const Matrix9d& kron_sum) {
  // Σ tr(Xᵀ A_iᵀ Y B_i) = vec(X)ᵀ C vec(Y), C[(a,b)→3a+b][(c,d)→3d+c] = Σ A_cb B_da, which is
  // kron_sum[3b+c][3a+d] with kron_sum = Σ vec(A) vec(B)ᵀ (column-major vecs).
  Matrix9d c;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int cc = 0; cc < 3; ++cc)
        for (int d = 0; d < 3; ++d) c(3 * a + b, 3 * d + cc) = kron_sum(3 * b + cc, 3 * a + d);
  Eigen::JacobiSVD<Matrix9d> svd(c, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d x = Eigen::Map<const Eigen::Matrix3d>(svd.matrixU().col(0).data());
  Eigen::Matrix3d y = Eigen::Map<const Eigen::Matrix3d>(svd.matrixV().col(0).data());
  if (x.determinant() < 0) {  // (−x, −y) is the same singular pair
    x = -x;
    y = -y;
  }
  return {Eigen::Quaterniond(ProjectToRotation(x)), Eigen::Quaterniond(ProjectToRotation(y))};
}

Eigen::Matrix4d KFromSignedSum(const Eigen::Matrix4d& sign_sum) {
  static const std::array<Eigen::Matrix4d, 16> basis = [] {
    std::array<Eigen::Matrix4d, 16> b;
    for (int k = 0; k < 4; ++k)
      for (int l = 0; l < 4; ++l) {
        const Eigen::Vector4d ek = Eigen::Vector4d::Unit(k), el = Eigen::Vector4d::Unit(l);
        const Eigen::Quaterniond qk(ek[0], ek[1], ek[2], ek[3]), ql(el[0], el[1], el[2], el[3]);
        b[4 * k + l] = LeftMultiplication(qk).transpose() * RightMultiplication(ql);
      }
    return b;
  }();
  Eigen::Matrix4d k = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) k += sign_sum(i, j) * basis[4 * i + j];
  return k;
}

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> ClsFromK(const Eigen::Matrix4d& k) {
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(k, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {FromCoeffs(svd.matrixU().col(0)), FromCoeffs(svd.matrixV().col(0))};
}

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> ClsFromKPaperEigen(const Eigen::Matrix4d& k) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> p(k * k.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> q(k.transpose() * k);
  const Eigen::Vector4d x = p.eigenvectors().col(3);  // eigenvalues ascend
  Eigen::Vector4d y = q.eigenvectors().col(3);
  if (x.dot(k * y) < 0) y = -y;  // the pair must give xᵀ K y > 0
  return {FromCoeffs(x), FromCoeffs(y)};
}

Eigen::MatrixXd InformationMatrix(std::span<const EstimationEpoch> epochs, const Eigen::Quaterniond& q_sg,
                                  const Eigen::Quaterniond& q_nnp, const NoiseModel& noise, bool with_time_offset) {
  return Accumulate(epochs, nullptr, q_sg, q_nnp, 0, noise, {.with_tau = with_time_offset}).h;
}

CramerRaoBound ComputeCramerRaoBound(std::span<const EstimationEpoch> epochs, const Eigen::Quaterniond& q_sg,
                                     const Eigen::Quaterniond& q_nnp, const NoiseModel& noise) {
  const Eigen::MatrixXd p = FlooredInverse(InformationMatrix(epochs, q_sg, q_nnp, noise, false));
  return {EulerSigma(q_sg, p.block<3, 3>(0, 0), true), EulerSigma(q_nnp, p.block<3, 3>(3, 3), false)};
}

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> MleIteration(std::span<const EstimationEpoch> epochs,
                                                               const Eigen::Quaterniond& q_sg,
                                                               const Eigen::Quaterniond& q_nnp,
                                                               const NoiseModel& noise) {
  Eigen::MatrixXd unused;
  return MleIterationWithInformation(epochs, q_sg, q_nnp, noise, &unused);
}

namespace {

template <typename Epochs>
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> MleStep(const Epochs& epochs, const Eigen::Quaterniond& q_sg,
                                                          const Eigen::Quaterniond& q_nnp, const NoiseModel& noise,
                                                          Eigen::MatrixXd* information) {
  const NormalEquations ne = Accumulate(epochs, nullptr, q_sg, q_nnp, 0, noise, {.residuals = true});
  const Eigen::VectorXd step = MinimumNormStep(ne.h, ne.g);
  *information = ne.h;
  return {(q_sg * ExpSo3(step.segment<3>(0))).normalized(), (ExpSo3(step.segment<3>(3)) * q_nnp).normalized()};
}

}  // namespace

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> MleIterationWithInformation(std::span<const EstimationEpoch> epochs,
                                                                              const Eigen::Quaterniond& q_sg,
                                                                              const Eigen::Quaterniond& q_nnp,
                                                                              const NoiseModel& noise,
                                                                              Eigen::MatrixXd* information) {
  return MleStep(epochs, q_sg, q_nnp, noise, information);
}

Observability ClassifyObservability(const Matrix6d& covariance, double* sigma_ratio, double* sigma_worst_rad) {
  Eigen::SelfAdjointEigenSolver<Matrix6d> eig(covariance);
  const double worst = std::sqrt(std::max(eig.eigenvalues().maxCoeff(), 0.0));
  const double best = std::sqrt(std::max(eig.eigenvalues().minCoeff(), 1e-300));
  const double ratio = worst / best;
  if (sigma_ratio != nullptr) *sigma_ratio = ratio;
  if (sigma_worst_rad != nullptr) *sigma_worst_rad = worst;
  if (ratio <= 20 && worst <= 0.1 * kDegToRad) return Observability::kOk;
  if (ratio <= 1000 && worst <= 1.0 * kDegToRad) return Observability::kWeak;
  return Observability::kNotObservable;
}

DecouplingEstimator::DecouplingEstimator(EstimatorOptions options) : options_(options) {
  if (options_.refine_running && options_.method == EstimationMethod::kMle && options_.ins_error_model.correlated()) {
    running_correlated_ = std::make_unique<RunningCorrelatedEstimate>(options_);
  }
}

DecouplingEstimator::~DecouplingEstimator() = default;
DecouplingEstimator::DecouplingEstimator(DecouplingEstimator&&) noexcept = default;
DecouplingEstimator& DecouplingEstimator::operator=(DecouplingEstimator&&) noexcept = default;

void RunningClsSums::Add(const EstimationEpoch& e) {
  constexpr double kStretchBreak = 0.70710678118654752;  // |q·q_prev| below cos 45°: > 90° apart
  Eigen::Vector4d a = Coeffs(e.q_ns), b = Coeffs(e.q_npg);
  const double da = a.dot(last_a_), db = b.dot(last_b_);
  if (da < 0) a = -a;
  if (db < 0) b = -b;
  if (count_ > 0 && (std::abs(da) < kStretchBreak || std::abs(db) < kStretchBreak)) {
    // A new stretch: its sign against the running estimate.
    const auto [x, y] = Solution();
    stretch_sign_ = EpochSign(e, x, y) * (da < 0 ? -1 : 1) * (db < 0 ? -1 : 1);
  }
  sign_sum_.noalias() += stretch_sign_ * a * b.transpose();
  last_a_ = a;
  last_b_ = b;
  ++count_;
}

Eigen::Matrix4d RunningClsSums::K() const { return KFromSignedSum(sign_sum_); }

std::pair<Eigen::Quaterniond, Eigen::Quaterniond> RunningClsSums::Solution() const { return ClsFromK(K()); }

void EpochLog::Append(std::span<const EstimationEpoch> epochs) {
  for (const EstimationEpoch& e : epochs) {
    if ((size_ & kMask) == 0) {
      chunks_.emplace_back();
      chunks_.back().reserve(kChunk);
    }
    chunks_.back().push_back(e);
    ++size_;
  }
}

void DecouplingEstimator::AddEpochs(std::span<const EstimationEpoch> batch) {
  for (const EstimationEpoch& e : batch) sums_.Add(e);
  epochs_.Append(batch);
  outlier_.resize(epochs_.size(), false);
  if (refined_) {
    NormalSums sums;
    sums.gate2 = Gate2();
    sums.fit = true;
    const bool mle = options_.method == EstimationMethod::kMle;
    for (const EstimationEpoch& e : batch) {
      AddEpochTerms(e, linear_x_, linear_y_, 0, linear_s_in_g_, false, false, mle, &sums);
    }
    AddSums(sums, &running_h_, &running_g_);
    running_fit_ += sums.fit_cost;
    running_gated_ += sums.gated;
  }
  if (running_correlated_) running_correlated_->Add(batch);
  if (options_.refine_running && epochs_.size() >= next_refinement_at_) Refine();
}

double DecouplingEstimator::Gate2() const {
  return options_.outlier_sigma ? *options_.outlier_sigma * *options_.outlier_sigma
                                : std::numeric_limits<double>::infinity();
}

void DecouplingEstimator::Relinearize(const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp) {
  MoveLinearPoint(q_sg, q_nnp);
  const bool mle = options_.method == EstimationMethod::kMle;
  NormalEquations ne =
      Accumulate(epochs_, nullptr, q_sg, q_nnp, 0, options_.noise, {.residuals = mle, .gate2 = Gate2(), .fit = mle});
  running_h_ = std::move(ne.h);
  running_g_ = std::move(ne.g);
  running_fit_ = ne.fit_cost;
  running_gated_ = ne.gated;
}

void DecouplingEstimator::MoveLinearPoint(const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp) {
  linear_x_ = q_sg;
  linear_y_ = q_nnp;
  linear_s_in_g_ = IhdstCovarianceInG(q_sg, options_.noise);
}

void DecouplingEstimator::Refine() {
  constexpr double kRelinearizeRad = 1e-5;
  ++refinements_;
  Estimate est;
  Eigen::MatrixXd information;
  if (!refined_) {
    // The first time: from CLS, over the stored epochs (3 iterations for the MLE).
    std::tie(est.q_sg, est.q_nnp) = sums_.Solution();
    if (options_.method == EstimationMethod::kMle) {
      for (int it = 0; it < 3; ++it) {
        std::tie(est.q_sg, est.q_nnp) = MleStep(epochs_, est.q_sg, est.q_nnp, options_.noise, &information);
        est.iterations = it + 1;
      }
      Relinearize(est.q_sg, est.q_nnp);
    } else {
      Relinearize(est.q_sg, est.q_nnp);
      information = running_h_;
    }
  } else if (options_.method == EstimationMethod::kMle) {
    // One Gauss–Newton step on the kept normal equations; the information is that at its start.
    information = running_h_;
    const Eigen::VectorXd step = MinimumNormStep(running_h_, running_g_);
    est.q_sg = (linear_x_ * ExpSo3(step.segment<3>(0))).normalized();
    est.q_nnp = (ExpSo3(step.segment<3>(3)) * linear_y_).normalized();
    est.iterations = 1;
    if (step.norm() > kRelinearizeRad) {
      Relinearize(est.q_sg, est.q_nnp);
    } else {
      running_g_ += running_h_ * step;
      MoveLinearPoint(est.q_sg, est.q_nnp);
    }
  } else {
    // CLS: the closed form, with the information kept (taken at the earlier closed forms).
    std::tie(est.q_sg, est.q_nnp) = sums_.Solution();
    if (AngleBetween(est.q_sg, linear_x_) + AngleBetween(est.q_nnp, linear_y_) > kRelinearizeRad) {
      Relinearize(est.q_sg, est.q_nnp);
    } else {
      MoveLinearPoint(est.q_sg, est.q_nnp);
    }
    information = running_h_;
  }
  est.time_offset_s = options_.pairing_time_offset_s;
  est.epochs_used = static_cast<int64_t>(epochs_.size());
  FillUncertainty(FlooredInverse(information), &est);
  refined_ = est;
  next_refinement_at_ = epochs_.size() + std::max<size_t>(epochs_.size() / 4, 1);
  // The correlated estimate needs some blocks before its model can be fitted; it starts from the
  // white refinement and then rebuilds from its own.
  constexpr size_t kCorrelatedStartEpochs = 500;
  if (running_correlated_ && epochs_.size() >= kCorrelatedStartEpochs && running_correlated_->RebuildDue()) {
    if (running_correlated_->built()) {
      const Estimate current = running_correlated_->Current(static_cast<int64_t>(epochs_.size()));
      running_correlated_->Rebuild(epochs_, current.q_sg, current.q_nnp);
    } else {
      running_correlated_->Rebuild(epochs_, est.q_sg, est.q_nnp);
    }
  }
}

absl::StatusOr<std::pair<Eigen::Quaterniond, Eigen::Quaterniond>> DecouplingEstimator::RunningAttitudes() const {
  if (epochs_.empty()) return absl::FailedPreconditionError("no paired epochs yet");
  if (running_correlated_ && running_correlated_->built()) {
    const Estimate e = running_correlated_->Current(static_cast<int64_t>(epochs_.size()));
    return std::make_pair(e.q_sg, e.q_nnp);
  }
  if (refined_ && options_.method == EstimationMethod::kMle) return std::make_pair(refined_->q_sg, refined_->q_nnp);
  return sums_.Solution();
}

absl::StatusOr<Estimate> DecouplingEstimator::RunningEstimate() const {
  if (epochs_.empty()) return absl::FailedPreconditionError("no paired epochs yet");
  if (running_correlated_ && running_correlated_->built()) {
    return running_correlated_->Current(static_cast<int64_t>(epochs_.size()));
  }
  Estimate est;
  if (refined_ && options_.method == EstimationMethod::kMle) est = *refined_;
  std::tie(est.q_sg, est.q_nnp) = *RunningAttitudes();
  est.time_offset_s = options_.pairing_time_offset_s;
  const double n_now = static_cast<double>(epochs_.size());
  est.epochs_used = static_cast<int64_t>(epochs_.size());
  if (refined_ && options_.method == EstimationMethod::kMle) {
    est.chi2 = running_fit_;
    est.dof = 3 * est.epochs_used - 6;
    est.past_gate = running_gated_;
  }
  if (refined_) {
    // Information grows with the number of epochs: scale the last refinement's covariance.
    const double scale = static_cast<double>(refined_->epochs_used) / n_now;
    FillUncertainty(refined_->covariance * scale, &est);
  } else {
    FillUncertainty(FlooredInverse(Accumulate(epochs_, nullptr, est.q_sg, est.q_nnp, 0, options_.noise, {}).h), &est);
  }
  return est;
}

absl::StatusOr<Estimate> DecouplingEstimator::Solve() {
  if (options_.method != EstimationMethod::kMle || !options_.ins_error_model.correlated()) return SolveWhite(false);
  // The white-noise MLE over every epoch is only the start: the gate and the estimate are
  // correlated_estimation's.
  ASSIGN_OR_RETURN(const Estimate start, SolveWhite(true));
  absl::StatusOr<Estimate> est = SolveWithInsErrorModel(
      epochs_, options_, start, start.time_offset_s - options_.pairing_time_offset_s, &outlier_);
  if (!est.ok() || options_.ins_error_model.kind != InsErrorModelKind::kAuto || est->ins_error->used.HasProcess()) {
    return est;
  }
  // The data show white noise only: the paper's model as declared, its gate and its fit, from
  // where the start had converged to.
  absl::StatusOr<Estimate> white = SolveWhite(false, &start);
  if (white.ok()) white->ins_error = est->ins_error;
  return white;
}

absl::StatusOr<Estimate> DecouplingEstimator::SolveWhite(bool start_only, const Estimate* from) {
  if (epochs_.empty()) return absl::FailedPreconditionError("no paired epochs to estimate from");
  if (options_.estimate_time_offset && options_.method != EstimationMethod::kMle) {
    return absl::InvalidArgumentError("estimating the time offset needs method mle");
  }
  const bool with_tau = options_.estimate_time_offset;
  const NoiseModel& noise = options_.noise;
  std::fill(outlier_.begin(), outlier_.end(), false);

  // Closed-form start over inliers, signs against the sign-free form.
  const auto cls = [&](Eigen::Quaterniond* qx, Eigen::Quaterniond* qy) {
    Matrix9d kron = Matrix9d::Zero();
    for (size_t i = 0; i < epochs_.size(); ++i) {
      if (outlier_[i]) continue;
      const Eigen::Matrix3d a = epochs_[i].q_ns.toRotationMatrix();
      const Eigen::Matrix3d b = epochs_[i].q_npg.toRotationMatrix();
      kron.noalias() += Eigen::Map<const Vector9d>(a.data()) * Eigen::Map<const Vector9d>(b.data()).transpose();
    }
    const auto [x0, y0] = SignFreeEstimate(kron);
    Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
    for (size_t i = 0; i < epochs_.size(); ++i) {
      if (outlier_[i]) continue;
      sum.noalias() += EpochSign(epochs_[i], x0, y0) * Coeffs(epochs_[i].q_ns) * Coeffs(epochs_[i].q_npg).transpose();
    }
    std::tie(*qx, *qy) = ClsFromK(KFromSignedSum(sum));
  };

  const bool correlated = start_only;
  Estimate est;
  double dtau = 0;
  int total_iterations = 0;
  if (from != nullptr && options_.method == EstimationMethod::kMle) {
    est.q_sg = from->q_sg;
    est.q_nnp = from->q_nnp;
    dtau = from->time_offset_s - options_.pairing_time_offset_s;
  } else {
    cls(&est.q_sg, &est.q_nnp);
  }
  const auto iterate = [&](int iterations) {
    for (int it = 0; it < iterations; ++it, ++total_iterations) {
      const NormalEquations ne =
          Accumulate(epochs_, &outlier_, est.q_sg, est.q_nnp, dtau, noise, {.with_tau = with_tau, .residuals = true});
      const Eigen::VectorXd step = MinimumNormStep(ne.h, ne.g);
      est.q_sg = (est.q_sg * ExpSo3(step.segment<3>(0))).normalized();
      est.q_nnp = (ExpSo3(step.segment<3>(3)) * est.q_nnp).normalized();
      if (with_tau) dtau += step[6];
      if (step.segment<6>(0).norm() < 1e-13 && (!with_tau || std::abs(step[6]) < 1e-10)) break;
    }
  };
  // d² of every epoch at the current estimate, under the declared white noise.
  std::vector<double> d2(epochs_.size());
  const auto distances = [&]() {
    const Eigen::Matrix3d r_x = est.q_sg.toRotationMatrix();
    const Eigen::Matrix3d s_in_g = r_x.transpose() * noise.IhdstCovariance() * r_x;
    for (size_t i = 0; i < epochs_.size(); ++i) {
      const EpochTerms t = Terms(epochs_[i], est.q_sg, est.q_nnp, dtau);
      d2[i] = t.e.dot((s_in_g + EpochInsCovariance(epochs_[i])).inverse() * t.e);
    }
  };
  for (int round = 0; round < 10; ++round) {
    if (options_.method == EstimationMethod::kMle) {
      // A start needs to be near, not converged: the correlated estimate iterates on from it.
      iterate(correlated ? std::min(options_.max_iterations, 4) : options_.max_iterations);
      if (round == 0 && epochs_.size() >= 20) {
        // A robust start where a quarter or more of the epochs are far off (contiguous bad blocks,
        // many gross outliers), which pull a least-squares start with them: concentration steps
        // of the least trimmed squares (Rousseeuw & Van Driessen's FAST-LTS), the MLE over the
        // half of the epochs with the smallest d², repeated while that half changes. Its
        // breakdown point is 50%; a clean flight never comes here.
        distances();
        const double gate2 = options_.outlier_sigma ? *options_.outlier_sigma * *options_.outlier_sigma : 25.0;
        const auto far = std::count_if(d2.begin(), d2.end(), [&](double d) { return d > gate2; });
        if (far * 4 >= static_cast<int64_t>(epochs_.size())) {
          for (int step = 0; step < 8; ++step) {
            std::vector<double> sorted = d2;
            const auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
            std::nth_element(sorted.begin(), mid, sorted.end());
            const double median = *mid;
            bool changed = false;
            for (size_t i = 0; i < epochs_.size(); ++i) {
              const bool flag = d2[i] > median;
              changed = changed || flag != outlier_[i];
              outlier_[i] = flag;
            }
            if (!changed) break;
            iterate(options_.max_iterations);
            distances();
          }
          std::fill(outlier_.begin(), outlier_.end(), false);
        }
      }
    } else if (round > 0) {
      cls(&est.q_sg, &est.q_nnp);
    }
    if (start_only) {
      est.iterations = total_iterations;
      est.time_offset_s = options_.pairing_time_offset_s + dtau;
      return est;
    }
    if (!options_.outlier_sigma || est.gate_rejected_all) break;
    // Gate every epoch (flagged ones too, so a wrongly flagged epoch can come back).
    distances();
    const double gate2 = *options_.outlier_sigma * *options_.outlier_sigma;
    bool changed = false;
    int64_t flagged = 0;
    for (size_t i = 0; i < epochs_.size(); ++i) {
      const bool flag = d2[i] > gate2;
      changed = changed || flag != outlier_[i];
      outlier_[i] = flag;
      flagged += flag;
    }
    if (flagged == static_cast<int64_t>(epochs_.size())) {
      // Nothing would be left: the gate is dropped and every epoch used, and the estimate says so
      // (its fit then shows how far the data are from the model).
      std::fill(outlier_.begin(), outlier_.end(), false);
      est.gate_rejected_all = true;
      continue;
    }
    if (!changed) break;
    if (options_.method == EstimationMethod::kCls) cls(&est.q_sg, &est.q_nnp);
  }
  est.iterations = total_iterations;
  est.outliers = std::count(outlier_.begin(), outlier_.end(), true);
  est.epochs_used = static_cast<int64_t>(epochs_.size()) - est.outliers;
  est.time_offset_s = options_.pairing_time_offset_s + dtau;
  est.time_offset_estimated = with_tau;
  const NormalEquations ne = Accumulate(epochs_, &outlier_, est.q_sg, est.q_nnp, dtau, noise,
                                        {.with_tau = with_tau, .residuals = true, .fit = true});
  est.chi2 = ne.fit_cost;
  est.dof = 3 * est.epochs_used - (with_tau ? 7 : 6);
  est.past_gate = est.outliers;
  Eigen::MatrixXd covariance = FlooredInverse(ne.h);
  if (options_.method == EstimationMethod::kCls) {
    // Unweighted least squares is not efficient: its covariance is the sandwich
    // (JᵀJ)⁻¹ (Jᵀ Σ J) (JᵀJ)⁻¹, not the inverse information.
    const Eigen::MatrixXd hu = Accumulate(epochs_, &outlier_, est.q_sg, est.q_nnp, 0, noise, {.unit_weights = true}).h;
    Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(6, 6);
    const Eigen::Matrix3d r_x = est.q_sg.toRotationMatrix();
    const Eigen::Matrix3d s_in_g = r_x.transpose() * noise.IhdstCovariance() * r_x;
    for (size_t i = 0; i < epochs_.size(); ++i) {
      if (outlier_[i]) continue;
      const EpochTerms t = Terms(epochs_[i], est.q_sg, est.q_nnp, 0);
      Eigen::Matrix<double, 3, 6> j;
      j << -Eigen::Matrix3d::Identity(), t.r_yb.transpose();
      meat += j.transpose() * (s_in_g + EpochInsCovariance(epochs_[i])) * j;
    }
    const Eigen::MatrixXd bread = FlooredInverse(hu);
    covariance = bread * meat * bread;
  }
  FillUncertainty(covariance, &est);
  return est;
}

}  // namespace starref
