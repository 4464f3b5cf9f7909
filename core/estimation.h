// estimation.h — the decoupling estimator of the installation error X = C_g^s and the INS
// misalignment Y = C_n'^n from A_i X = Y B_i, A_i = C_s^n(t_i), B_i = C_g^n'(t_i) (design §6).
//
// Methods:
//  - CLS, the paper's constrained least squares: max xᵀ K y over unit quaternions, with
//    K = Σ s_i L(q_A,i)ᵀ R(q_B,i) (its top singular pair, equivalently the top eigenvectors of the
//    paper's P = K Kᵀ and Q = Kᵀ K). The per-epoch signs s_i are resolved first against a sign-free
//    estimate: the rotation-matrix (Kronecker) form max Σ tr(Xᵀ A_iᵀ Y B_i), linear in vec X and
//    vec Y and blind to quaternion signs (Shah 2013).
//  - MLE (default): Gauss–Newton on SO(3)×SO(3) (and optionally the time offset τ) from CLS,
//    residual e_i = Log((A_i X)ᵀ Y B_i) in the g frame with covariance Xᵀ Σ_s X + Σ_b,i (IHDST noise
//    anisotropic in s, INS Euler-angle noise mapped to g). Perturbations: X ← X·Exp(δx) (g frame),
//    Y ← Exp(δy)·Y (n frame).
// Both reject gross IHDST outliers with a Mahalanobis gate (d_i = √(e_iᵀ W_i e_i) > outlier_sigma)
// and re-solve until the set of flagged epochs stops changing.
//
// Running mode: AddEpochs accumulates K's sufficient statistic, Σ s_i q_A q_Bᵀ (a 4×4 sum; q_A is
// EstimationEpoch::q_ns, q_B is q_npg), at a cost proportional to the batch. Its signs come from
// continuity: epochs arrive in time order, and consecutive attitudes a tracker period apart are
// far less than 90° apart, so each of q_A and q_B is
// made continuous with its predecessor, and s_i is then the same for a whole stretch of epochs.
// Where consecutive attitudes are more than 90° apart (a gap in the data) a new stretch begins
// and its sign is taken against the running estimate. On a geometric schedule — once 50 epochs
// are stored, then whenever their number has grown by a quarter since the last time — it also
// refines over all stored epochs: Gauss–Newton iterations of the MLE (3 from CLS the first time,
// then one Gauss–Newton step from the previous refinement), with the information matrix at the
// start of the step (MLE), or the information matrix at the CLS estimate (CLS). Only the first is
// a pass over the stored epochs: from then on the normal equations are kept, each epoch's terms
// taken as it arrives at the last refinement's point and, when a step moves that point, the
// gradient of the epochs already in carried to the new point to first order (g + H·Δ). Once the
// estimate has settled the steps are microradians, and what the first order leaves out is far
// below σ (estimation_test holds the running estimates to the full passes'). A step above
// 1e-5 rad (2″), as early in a flight, re-linearises every stored epoch instead. So a refinement
// costs O(1) however long the flight, and each epoch is linearised once. RunningEstimate() is
// O(1): the closed-form CLS (CLS) or the last refinement (MLE), with the last refinement's
// covariance scaled by N_then / N_now.
// Solve() runs the chosen method over all stored epochs, with outlier rejection.
//
// Observability (from the 6×6 covariance P = H⁻¹ of the six error angles, H the information):
// with σ_best² and σ_worst² its smallest and largest eigenvalues, r = σ_worst / σ_best,
//   OK             r ≤ 20 and σ_worst ≤ 0.1°
//   WEAK           r ≤ 1000 and σ_worst ≤ 1°, otherwise
//   NOT_OBSERVABLE (constant attitude and rotation about one axis, such as yaw-only level turns).
#ifndef STARREF_CORE_ESTIMATION_H_
#define STARREF_CORE_ESTIMATION_H_

#include <array>
#include <memory>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/ins_error_fit.h"
#include "core/ins_error_model.h"
#include "core/noise_model.h"
#include "core/rotation.h"

namespace starref {

enum class EstimationMethod { kCls, kMle };
enum class Observability { kNotObservable, kWeak, kOk };

absl::StatusOr<EstimationMethod> ParseEstimationMethod(absl::string_view name);  // mle | cls

// One paired epoch as the estimator keeps it (112 bytes).
struct EstimationEpoch {
  Eigen::Quaterniond q_ns;   // A = C_s^n: the tracker in the true navigation frame
  Eigen::Quaterniond q_npg;  // B = C_g^n' ("np" is n′, the INS's frame), paired with time offset τ0
  int64_t t_ns = 0;          // TaiTime
  Eigen::Vector3f rate_g;    // INS body rate, rad/s, for dB/dτ (float: 1e-7 relative is plenty)
  // INS noise covariance in g (xx, yy, zz, xy, xz, yz), rad²: NoiseModel::InsCovariance.
  std::array<float, 6> ins_cov;
  // (1 − f)² + f²: the share of one sample's INS noise variance left in an attitude interpolated at
  // fraction f between two samples, if that noise is white. Only the fit statistic (χ²) uses it:
  // the weights keep the whole variance, which real INS noise, correlated over the 10 ms between
  // samples, keeps too — so σ is never optimistic, and conservative for white noise.
  float ins_averaging = 1;
};
static_assert(sizeof(EstimationEpoch) <= 112, "an epoch must stay small: 10 h at 25 Hz is 900,000 of them");

// Stored epochs in chunks of 4,096 that never move: appending does not copy what is stored (a
// growing vector would copy it all at each doubling, into memory touched for the first time).
class EpochLog {
 public:
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  const EstimationEpoch& operator[](size_t i) const { return chunks_[i >> kShift][i & kMask]; }
  void Append(std::span<const EstimationEpoch> epochs);

 private:
  static constexpr size_t kShift = 12, kChunk = size_t{1} << kShift, kMask = kChunk - 1;
  std::vector<std::vector<EstimationEpoch>> chunks_;  // each reserved to kChunk
  size_t size_ = 0;
};

// Builds an EstimationEpoch; `noise` maps the INS Euler-angle noise at q_npg's attitude.
// `ins_fraction`: where between two INS samples q_npg was interpolated.
EstimationEpoch MakeEstimationEpoch(int64_t t_ns, const Eigen::Quaterniond& q_ns, const Eigen::Quaterniond& q_npg,
                                    const Eigen::Vector3d& rate_g, const NoiseModel& noise, double ins_fraction = 0);

struct EstimatorOptions {
  EstimationMethod method = EstimationMethod::kMle;
  NoiseModel noise = NoiseModel::Default();
  bool estimate_time_offset = false;  // MLE only
  // With the offset, its drift: τ(t) = τ0 + κ·(t − t_mid) (core/clock_drift.h); MLE only.
  bool estimate_clock_drift = false;
  // Refine the running estimate on the geometric schedule below: live sessions turn it on; an
  // offline assessment only needs Solve().
  bool refine_running = false;
  double pairing_time_offset_s = 0;  // τ0 the epochs were paired with
  // The Mahalanobis gate of the outlier rejection, σ (at least 2); nullopt: no rejection.
  std::optional<double> outlier_sigma = 5;
  int max_iterations = 30;
  // The INS's error (ins_error_model.h). MLE only: CLS, the paper's method, takes its noise as
  // white whatever this says.
  InsErrorModel ins_error_model = InsErrorModel::Auto();
};

// What an estimate under a correlated INS error model used and found (correlated_estimation.h).
struct InsErrorFit {
  InsErrorModel requested;          // as asked: auto, or the given process
  InsErrorModel used;               // the process fitted (auto) or given; none found: no process
  // The INS's white level per Euler angle, fitted from the fast residuals, and as declared
  // (NoiseModel::ins_euler_rad).
  Eigen::Vector3d white_euler_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d declared_white_euler_rad = Eigen::Vector3d::Zero();
  std::array<AxisFit, 3> axes{};    // auto: the fit per navigation axis (north, east, down)
  // The fit split in two: the fast residuals under the declared white noise, and the block means
  // whitened by the process.
  double fast_chi2 = 0, slow_chi2 = 0;
  int64_t fast_dof = 0, slow_dof = 0;
  int64_t blocks = 0;
  double block_s = 1;
};

struct Estimate {
  Eigen::Quaterniond q_sg = Eigen::Quaterniond::Identity();   // X = C_g^s, the installation
  Eigen::Quaterniond q_nnp = Eigen::Quaterniond::Identity();  // Y = C_n'^n, the misalignment ("np" is n′)
  double time_offset_s = 0;
  bool time_offset_estimated = false;
  // Covariance of (δx, δy[, δτ]) in rad² (s² for τ); 6×6 or 7×7.
  Eigen::MatrixXd covariance;
  // Under a correlated INS error: the covariance the motion alone would give were the INS's noise
  // white (6×6), which observability and the weakest direction describe; the slow error's share of
  // σ is no matter of motion. Empty: `covariance` is it.
  Eigen::MatrixXd geometry_covariance;
  const Eigen::MatrixXd& GeometryCovariance() const {
    return geometry_covariance.size() > 0 ? geometry_covariance : covariance;
  }
  // σ of the Z-Y-X Euler angles of X and Y, rad (capped at π: unknown).
  Eigen::Vector3d x_euler_sigma_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d y_euler_sigma_rad = Eigen::Vector3d::Zero();
  double time_offset_sigma_s = 0;
  Observability observability = Observability::kNotObservable;
  double sigma_ratio = 0;      // r above
  double sigma_worst_rad = 0;  // σ_worst above
  int64_t epochs_used = 0;
  int64_t outliers = 0;
  int iterations = 0;
  // The fit: χ² = Σ eᵀ (Σ_s + a·Σ_ins)⁻¹ e of the epochs used, under the declared noise model (a:
  // EstimationEpoch::ins_averaging), with dof = 3·epochs − 6 (− 1 with τ). χ²/dof near 1: the
  // noise model holds; far above: σ is too optimistic. Running estimates: each epoch's term at the
  // estimate of the last full pass, or of its arrival after it (MLE only).
  double chi2 = 0;
  int64_t dof = -1;  // −1: not computed (a running CLS estimate, or one before the first refinement)
  // Every epoch failed the outlier gate, so none was rejected: the data do not fit the model and
  // its settings at all (a clock offset, the noise model, the time scale).
  bool gate_rejected_all = false;
  // Epochs past the outlier gate: the outliers of Solve(); for running estimates (which reject
  // none) those past it when they arrived.
  int64_t past_gate = 0;
  // Under a correlated INS error model (MLE): what it used and found.
  std::optional<InsErrorFit> ins_error;
  double ChiSquarePerDof() const { return dof > 0 ? chi2 / static_cast<double>(dof) : 0; }
};

// The running sufficient statistic of the CLS, Σ s_i q_A,i q_B,iᵀ, with its signs from continuity
// (see the file comment). Adding an epoch is a few dozen floating-point operations.
class RunningClsSums {
 public:
  void Add(const EstimationEpoch& e);
  // K = Σ s_i L(q_A)ᵀ R(q_B) and the CLS solution from it.
  Eigen::Matrix4d K() const;
  std::pair<Eigen::Quaterniond, Eigen::Quaterniond> Solution() const;
  int64_t count() const { return count_; }

 private:
  Eigen::Matrix4d sign_sum_ = Eigen::Matrix4d::Zero();
  Eigen::Vector4d last_a_ = Eigen::Vector4d::Zero(), last_b_ = Eigen::Vector4d::Zero();
  double stretch_sign_ = 1;
  int64_t count_ = 0;
};

class RunningCorrelatedEstimate;

class DecouplingEstimator {
 public:
  explicit DecouplingEstimator(EstimatorOptions options);
  ~DecouplingEstimator();
  DecouplingEstimator(DecouplingEstimator&&) noexcept;
  DecouplingEstimator& operator=(DecouplingEstimator&&) noexcept;

  const EstimatorOptions& options() const { return options_; }

  // Stores the epochs and adds them to the running sums. Cost proportional to the batch.
  void AddEpochs(std::span<const EstimationEpoch> epochs);

  // The running estimate (see the file comment), O(1); no outlier rejection.
  // FailedPrecondition before any epoch.
  absl::StatusOr<Estimate> RunningEstimate() const;
  // The attitudes of RunningEstimate() (q_sg, q_nnp), without the uncertainty and observability that
  // cost most of it: for what needs only the estimate's rotations.
  // How many times the running estimate was re-linearised over every epoch so far.
  size_t refinements() const { return refinements_; }
  absl::StatusOr<std::pair<Eigen::Quaterniond, Eigen::Quaterniond>> RunningAttitudes() const;

  // The chosen method over every stored epoch, with outlier rejection; flags outliers.
  absl::StatusOr<Estimate> Solve();

  const EpochLog& epochs() const { return epochs_; }
  const std::vector<bool>& outlier_flags() const { return outlier_; }

 private:
  EstimatorOptions options_;
  EpochLog epochs_;
  std::vector<bool> outlier_;
  RunningClsSums sums_;
  // The white-noise MLE (or CLS) with its gate; `start_only`: the MLE over every epoch without the
  // gate, as the start of a correlated estimate; `from`: an MLE's starting point instead of CLS.
  absl::StatusOr<Estimate> SolveWhite(bool start_only, const Estimate* from = nullptr);
  // The last refinement and when the next is due.
  void Refine();
  // Normal equations (H, and g for the MLE) of every stored epoch, linearised at linear_x_ and
  // linear_y_: from the first refinement on, each epoch is added as it arrives.
  void Relinearize(const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp);
  void MoveLinearPoint(const Eigen::Quaterniond& q_sg, const Eigen::Quaterniond& q_nnp);
  double Gate2() const;  // the outlier gate on eᵀ W e (infinite without rejection)
  std::optional<Estimate> refined_;
  size_t next_refinement_at_ = 50;
  size_t refinements_ = 0;
  Eigen::MatrixXd running_h_;
  Eigen::VectorXd running_g_;
  Eigen::Quaterniond linear_x_ = Eigen::Quaterniond::Identity(), linear_y_ = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d linear_s_in_g_ = Eigen::Matrix3d::Zero();  // the IHDST covariance in g at linear_x_
  // The fit statistic of the stored epochs, each at the point it was linearised at (MLE), and how
  // many were past the outlier gate there.
  double running_fit_ = 0;
  int64_t running_gated_ = 0;
  // Under a correlated INS error model (MLE, live): the running estimate its way.
  std::unique_ptr<RunningCorrelatedEstimate> running_correlated_;
};

// --- The building blocks, exposed for tests and benchmarks. ---

// Left and right multiplication matrices: p ⊗ r = L(p)·r and r ⊗ q = R(q)·r, [w, x, y, z].
Eigen::Matrix4d LeftMultiplication(const Eigen::Quaterniond& p);
Eigen::Matrix4d RightMultiplication(const Eigen::Quaterniond& q);

// Sign-free estimate from Σ vec(A_i) vec(B_i)ᵀ (column-major vec of the rotation matrices).
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> SignFreeEstimate(const Eigen::Matrix<double, 9, 9>& kron_sum);

// K = Σ s_i L(q_A)ᵀ R(q_B) from Σ s_i q_A q_Bᵀ (K is linear in that sum).
Eigen::Matrix4d KFromSignedSum(const Eigen::Matrix4d& sign_sum);

// The CLS solution from K: its top singular pair (q_sg, q_nnp).
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> ClsFromK(const Eigen::Matrix4d& k);
// The same by the paper's form: top eigenvectors of P = K Kᵀ (q_sg) and Q = Kᵀ K (q_nnp).
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> ClsFromKPaperEigen(const Eigen::Matrix4d& k);

// The Fisher information of (δx, δy[, δτ]) for these epochs at (q_sg, q_nnp) under `noise`;
// its inverse is the Cramér–Rao bound.
Eigen::MatrixXd InformationMatrix(std::span<const EstimationEpoch> epochs, const Eigen::Quaterniond& q_sg,
                                  const Eigen::Quaterniond& q_nnp, const NoiseModel& noise, bool with_time_offset);

// The Cramér–Rao bound as σ of the Euler angles of X and Y (rad), for these epochs at the true
// (q_sg, q_nnp): what any unbiased estimator can at best achieve.
struct CramerRaoBound {
  Eigen::Vector3d x_euler_sigma_rad;
  Eigen::Vector3d y_euler_sigma_rad;
};
CramerRaoBound ComputeCramerRaoBound(std::span<const EstimationEpoch> epochs, const Eigen::Quaterniond& q_sg,
                                     const Eigen::Quaterniond& q_nnp, const NoiseModel& noise);

// One Gauss–Newton iteration of the MLE (without the time offset) over all `epochs` from
// (q_sg, q_nnp); returns the updated pair. Solve() iterates this; exposed for benchmarks.
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> MleIteration(std::span<const EstimationEpoch> epochs,
                                                               const Eigen::Quaterniond& q_sg,
                                                               const Eigen::Quaterniond& q_nnp,
                                                               const NoiseModel& noise);

// The same, also returning the information matrix of that pass (at the starting point).
std::pair<Eigen::Quaterniond, Eigen::Quaterniond> MleIterationWithInformation(std::span<const EstimationEpoch> epochs,
                                                                              const Eigen::Quaterniond& q_sg,
                                                                              const Eigen::Quaterniond& q_nnp,
                                                                              const NoiseModel& noise,
                                                                              Eigen::MatrixXd* information);

// The residual rotation vector of one epoch in g, e = Log((A X)ᵀ Y B(τ)), at `dtau` from the
// pairing offset; `r_yb` receives C(Y B).
Eigen::Vector3d EpochResidual(const EstimationEpoch& epoch, const Eigen::Quaterniond& q_sg,
                              const Eigen::Quaterniond& q_nnp, double dtau, Eigen::Matrix3d* r_yb);

// An epoch's stored INS noise covariance in g (EstimationEpoch::ins_cov as a matrix).
Eigen::Matrix3d EpochInsCovariance(const EstimationEpoch& epoch);

// The IHDST noise covariance in g at installation q_sg.
Eigen::Matrix3d IhdstCovarianceInG(const Eigen::Quaterniond& q_sg, const NoiseModel& noise);

// Inverse of a symmetric positive semi-definite matrix with eigenvalues floored at 1e-15 of the
// largest: an unobservable direction gets a huge variance instead of a division by zero.
Eigen::MatrixXd FlooredInverse(const Eigen::MatrixXd& h);

// Fills the σ, observability and covariance of an estimate from its covariance.
void FillUncertainty(const Eigen::MatrixXd& covariance, Estimate* estimate);

// Classifies the 6×6 covariance of the error angles (see the file comment).
Observability ClassifyObservability(const Eigen::Matrix<double, 6, 6>& covariance, double* sigma_ratio,
                                    double* sigma_worst_rad);

absl::string_view ObservabilityName(Observability o);  // "OBSERVABILITY_OK", ...

}  // namespace starref

#endif  // STARREF_CORE_ESTIMATION_H_
