// Tests of the decoupling estimator: exact recovery, the paper's experiment, Monte Carlo against
// the Cramér–Rao bound, observability, time offset and outliers. Seeded, never from the clock.
#include "core/estimation.h"

#include <cmath>
#include <random>

#include "core/sim.h"
#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::RotationNear;

// Components of unit quaternions through one 4×4 product: a few ulp of 1.
constexpr double kQuaternionProductTolerance = 1e-15;
// K from the signed sum and Σ s L(q_A)ᵀ R(q_B) add thousands of terms in different orders
// (relative rounding ≲ N·ε ≈ 1e-12); a wrong map would be off by order 1.
constexpr double kSignedSumRelative = 1e-9;
// The running σ is the last refinement's, which the geometric schedule lets fall up to a quarter
// of the epochs behind, rescaled for their number but not their geometry.
constexpr double kRunningSigmaRelative = 0.15;
// An RMS over 100 trials has a relative σ of 1/√200 ≈ 7%: 15% is about 2σ.
constexpr double kReportedSigmaRelative = 0.15;
// σ_τ ≈ 0.034 ms for the paper's experiment (docs/accuracy.md): 0.2 ms is about 6σ and a fiftieth
// of the 10 ms offset.
constexpr double kTimeOffsetToleranceS = 2e-4;

Eigen::Vector3d EulerVector(const Eigen::Quaterniond& q) {
  const EulerZyx e = EulerFromQuaternion(q);
  return {e.roll, e.pitch, e.yaw};
}
Eigen::Vector3d EulerVector(const EulerZyx& e) { return {e.roll, e.pitch, e.yaw}; }
Eigen::Vector3d EulerError(const Eigen::Quaterniond& q, const EulerZyx& truth) {
  const Eigen::Vector3d d = EulerVector(q) - EulerVector(truth);
  return {WrapPi(d[0]), WrapPi(d[1]), WrapPi(d[2])};
}

absl::StatusOr<Estimate> SolveEpochs(const std::vector<EstimationEpoch>& epochs, EstimatorOptions options) {
  DecouplingEstimator estimator(options);
  estimator.AddEpochs(epochs);
  return estimator.Solve();
}

TEST(QuaternionMatrices, MultiplyAsTheProductsDo) {
  const Eigen::Quaterniond p = Eigen::Quaterniond(0.3, -0.2, 0.9, 0.1).normalized();
  const Eigen::Quaterniond r = Eigen::Quaterniond(-0.5, 0.4, 0.1, 0.7).normalized();
  const Eigen::Quaterniond pr = p * r;
  const Eigen::Vector4d rv(r.w(), r.x(), r.y(), r.z());
  EXPECT_NEAR((LeftMultiplication(p) * rv - Eigen::Vector4d(pr.w(), pr.x(), pr.y(), pr.z())).norm(), 0,
              kQuaternionProductTolerance);
  const Eigen::Vector4d pv(p.w(), p.x(), p.y(), p.z());
  EXPECT_NEAR((RightMultiplication(r) * pv - Eigen::Vector4d(pr.w(), pr.x(), pr.y(), pr.z())).norm(), 0,
              kQuaternionProductTolerance);
}

Eigen::Vector3d RandomEuler(std::mt19937_64& rng, double max_rad) {
  std::uniform_real_distribution<double> u(-max_rad, max_rad);
  return {u(rng), u(rng) / 2, u(rng)};
}

TEST(DecouplingEstimator, RecoversXAndYExactlyFromNoiseFreeDataWhateverTheSigns) {
  // Installation rotations up to 180°, random input signs, both methods: 1e-9 rad.
  std::mt19937_64 rng(42);
  for (int trial = 0; trial < 12; ++trial) {
    SimulationConfig c = PaperExperiment(1, 100 + trial);
    c.noise_free = true;
    c.duration_s = 120;
    const double big = trial < 4 ? kPi : (trial < 8 ? kPi / 2 : 0.02);
    Eigen::Vector3d x = RandomEuler(rng, big), y = RandomEuler(rng, 0.05);
    if (trial == 0) x = {kPi, 0, 0};  // exactly 180° about x
    if (trial == 1) x = {0, 0, kPi};  // exactly 180° about the boresight
    c.installation = {x[0], x[1], x[2]};
    c.misalignment = {y[0], y[1], y[2]};
    const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
    const Eigen::Quaterniond qx = QuaternionFromEuler(c.installation), qy = QuaternionFromEuler(c.misalignment);
    for (EstimationMethod m : {EstimationMethod::kCls, EstimationMethod::kMle}) {
      SCOPED_TRACE(absl::StrFormat("trial %d method %d", trial, static_cast<int>(m)));
      absl::StatusOr<Estimate> est = SolveEpochs(epochs, {.method = m, .noise = c.noise});
      ASSERT_THAT(est, IsOk());
      EXPECT_THAT(est->q_sg, RotationNear(qx, 1e-9));
      EXPECT_THAT(est->q_nnp, RotationNear(qy, 1e-9));
      // The estimate reproduces A_i X = Y B_i for every epoch.
      for (size_t i = 0; i < epochs.size(); i += 500) {
        EXPECT_THAT(epochs[i].q_ns * est->q_sg, RotationNear(est->q_nnp * epochs[i].q_npg, 1e-9));
      }
    }
  }
}

TEST(Cls, ThePapersSolutionWithSignsAsTheyComeFailsAndOursDoesNot) {
  // A tracker and an INS that keep w ≥ 0: the naive K = Σ L(q_A)ᵀ R(q_B) mixes
  // terms of both signs and its top singular pair is far from the truth.
  SimulationConfig c = PaperExperiment(1, 17);
  c.installation = {kPi * 0.9, 0.2, -0.4};  // a mounting rotated near 180°
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  Eigen::Matrix4d naive = Eigen::Matrix4d::Zero();
  for (const EstimationEpoch& e : epochs) {
    naive += LeftMultiplication(Canonical(e.q_ns)).transpose() * RightMultiplication(Canonical(e.q_npg));
  }
  const auto [nx, ny] = ClsFromK(naive);
  const Eigen::Quaterniond qx = QuaternionFromEuler(c.installation);
  const double naive_error = AngleBetween(nx, qx) * kRadToDeg;
  std::printf("naive 4x4 solution off by %.1f deg\n", naive_error);
  EXPECT_GT(naive_error, 10.0);  // measured: 180°
  const Estimate ours = *SolveEpochs(epochs, {.method = EstimationMethod::kCls, .noise = c.noise});
  EXPECT_THAT(ours.q_sg, RotationNear(qx, 10 * kArcsecToRad));
}

TEST(DecouplingEstimator, DoesNotDependOnEpochOrderOrSigns) {
  SimulationConfig c = PaperExperiment(1, 7);
  std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const Estimate a = *SolveEpochs(epochs, {.noise = c.noise});
  std::mt19937_64 rng(9);
  std::shuffle(epochs.begin(), epochs.end(), rng);
  for (EstimationEpoch& e : epochs) {
    e.q_ns.coeffs() = -e.q_ns.coeffs();
  }
  const Estimate b = *SolveEpochs(epochs, {.noise = c.noise});
  EXPECT_THAT(b.q_sg, RotationNear(a.q_sg, 1e-12));
  EXPECT_THAT(b.q_nnp, RotationNear(a.q_nnp, 1e-12));
}

TEST(Cls, ThePapersEigenFormEqualsTheSvdOfK) {
  SimulationConfig c = PaperExperiment(3, 11);
  DecouplingEstimator estimator({.method = EstimationMethod::kCls, .noise = c.noise});
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  estimator.AddEpochs(epochs);
  // Rebuild K with signs against the truth and solve it both ways.
  const Eigen::Quaterniond qx = QuaternionFromEuler(c.installation), qy = QuaternionFromEuler(c.misalignment);
  Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
  for (const EstimationEpoch& e : epochs) {
    const double s = (e.q_ns * qx).coeffs().dot((qy * e.q_npg).coeffs()) < 0 ? -1 : 1;
    sum += s * Eigen::Vector4d(e.q_ns.w(), e.q_ns.x(), e.q_ns.y(), e.q_ns.z()) *
           Eigen::Vector4d(e.q_npg.w(), e.q_npg.x(), e.q_npg.y(), e.q_npg.z()).transpose();
  }
  // K is linear in the signed sum: check it against the direct Σ s L(q_A)ᵀ R(q_B).
  Eigen::Matrix4d direct = Eigen::Matrix4d::Zero();
  for (const EstimationEpoch& e : epochs) {
    const double s = (e.q_ns * qx).coeffs().dot((qy * e.q_npg).coeffs()) < 0 ? -1 : 1;
    direct += s * LeftMultiplication(e.q_ns).transpose() * RightMultiplication(e.q_npg);
  }
  const Eigen::Matrix4d k = KFromSignedSum(sum);
  EXPECT_NEAR((k - direct).norm(), 0, kSignedSumRelative * direct.norm());
  const auto [x1, y1] = ClsFromK(k);
  const auto [x2, y2] = ClsFromKPaperEigen(k);
  EXPECT_THAT(x1, RotationNear(x2, 1e-12));
  EXPECT_THAT(y1, RotationNear(y2, 1e-12));
  // And the running closed form is that same solution.
  const Estimate running = *estimator.RunningEstimate();
  EXPECT_THAT(running.q_sg, RotationNear(x1, 1e-12));
  EXPECT_THAT(running.q_nnp, RotationNear(y1, 1e-12));
}

TEST(DecouplingEstimator, RunningEstimateInBatchesEqualsOneBatch) {
  SimulationConfig c = PaperExperiment(1, 13);
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  // The closed form depends only on the sums: batching changes nothing.
  DecouplingEstimator whole({.method = EstimationMethod::kCls, .noise = c.noise});
  DecouplingEstimator batched({.method = EstimationMethod::kCls, .noise = c.noise});
  whole.AddEpochs(epochs);
  for (size_t i = 0; i < epochs.size(); i += 100) {
    batched.AddEpochs(std::span(epochs).subspan(i, std::min<size_t>(100, epochs.size() - i)));
  }
  EXPECT_THAT(batched.RunningEstimate()->q_sg, RotationNear(whole.RunningEstimate()->q_sg, 1e-12));
  EXPECT_THAT(batched.RunningEstimate()->q_nnp, RotationNear(whole.RunningEstimate()->q_nnp, 1e-12));
  // The running MLE, refined on its schedule, is within a tenth of σ of the final solution, and
  // its σ (scaled from the last refinement) within 15% of the final σ.
  DecouplingEstimator mle({.noise = c.noise, .refine_running = true});
  for (size_t i = 0; i < epochs.size(); i += 100) {
    mle.AddEpochs(std::span(epochs).subspan(i, std::min<size_t>(100, epochs.size() - i)));
  }
  const Estimate running = *mle.RunningEstimate();
  const Estimate final_estimate = *mle.Solve();
  const double sigma = final_estimate.x_euler_sigma_rad.minCoeff();
  EXPECT_THAT(running.q_sg, RotationNear(final_estimate.q_sg, 0.1 * sigma));
  EXPECT_THAT(running.q_nnp, RotationNear(final_estimate.q_nnp, 0.1 * sigma));
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(running.x_euler_sigma_rad[i] / final_estimate.x_euler_sigma_rad[i], 1.0, kRunningSigmaRelative);
  }
}

TEST(DecouplingEstimator, RunningAttitudesAreThoseOfTheRunningEstimate) {
  // The cheap form the server uses between running estimates must give the same rotations, for
  // the closed form and for the MLE before and after its refinements (from 50 epochs on).
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(PaperExperiment(1, 5));
  for (EstimationMethod method : {EstimationMethod::kCls, EstimationMethod::kMle}) {
    DecouplingEstimator estimator({.method = method, .refine_running = true});
    EXPECT_EQ(estimator.RunningAttitudes().status().code(), absl::StatusCode::kFailedPrecondition);
    for (size_t i = 0; i < 400; i += 7) {
      estimator.AddEpochs(std::span(epochs).subspan(i, 7));
      const auto [q_sg, q_nnp] = *estimator.RunningAttitudes();
      const Estimate full = *estimator.RunningEstimate();
      EXPECT_EQ(q_sg.coeffs(), full.q_sg.coeffs()) << "after " << i + 7 << " epochs";
      EXPECT_EQ(q_nnp.coeffs(), full.q_nnp.coeffs()) << "after " << i + 7 << " epochs";
    }
  }
}

TEST(DecouplingEstimator, RefinementsOnKeptNormalEquationsMatchFullPasses) {
  // The running refinements keep the normal equations instead of passing over every stored
  // epoch again. The reference is the full-pass schedule built here from the public building
  // blocks: CLS and 3 MLE iterations over the first 50 epochs, then at each growth by a quarter one
  // iteration over all epochs from the previous result; for CLS, the information matrix over all
  // epochs at the closed form. Epochs arrive one at a time, so the refinement points are exact.
  const SimulationConfig c = PaperExperiment(1, 21);
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  for (EstimationMethod method : {EstimationMethod::kMle, EstimationMethod::kCls}) {
    SCOPED_TRACE(method == EstimationMethod::kMle ? "mle" : "cls");
    // The white running estimate's kept normal equations (a correlated model's has tests of its own).
    DecouplingEstimator estimator(
        {.method = method, .noise = c.noise, .refine_running = true, .ins_error_model = InsErrorModel::None()});
    RunningClsSums sums;
    Eigen::Quaterniond x, y;
    double worst_arcsec = 0, worst_sigma_ratio = 0;
    size_t at = 50, fed = 0, points = 0;
    while (at <= epochs.size()) {
      for (; fed < at; ++fed) {
        estimator.AddEpochs(std::span(epochs).subspan(fed, 1));
        sums.Add(epochs[fed]);
      }
      const std::span<const EstimationEpoch> stored(epochs.data(), at);
      Eigen::MatrixXd information;
      if (method == EstimationMethod::kMle) {
        if (points == 0) std::tie(x, y) = sums.Solution();
        for (int it = 0; it < (points == 0 ? 3 : 1); ++it) {
          std::tie(x, y) = MleIterationWithInformation(stored, x, y, c.noise, &information);
        }
      } else {
        std::tie(x, y) = sums.Solution();
        information = InformationMatrix(stored, x, y, c.noise, false);
      }
      const Estimate running = *estimator.RunningEstimate();
      const Eigen::MatrixXd p = information.inverse();
      worst_arcsec = std::max(
          {worst_arcsec, AngleBetween(running.q_sg, x) * kRadToArcsec, AngleBetween(running.q_nnp, y) * kRadToArcsec});
      for (int i = 0; i < 3; ++i) {
        const double full_sigma = std::sqrt(p(i, i)), kept_sigma = std::sqrt(running.covariance(i, i));
        worst_sigma_ratio = std::max(worst_sigma_ratio, std::abs(kept_sigma / full_sigma - 1));
      }
      ++points;
      at += std::max<size_t>(at / 4, 1);
    }
    std::printf("%zu refinements: rotations within %.2e arcsec of the full passes, sigma within %.2e\n", points,
                worst_arcsec, worst_sigma_ratio);
    EXPECT_GE(points, 20u);
    // σ is about 0.5 arcsec here: 1e-4 arcsec is 2e-4 of it.
    EXPECT_LT(worst_arcsec, 1e-4);
    EXPECT_LT(worst_sigma_ratio, 1e-3);
  }
}

TEST(EpochLog, HoldsEveryEpochInOrderAcrossChunks) {
  // Appended in pieces of 1 to 5,000 epochs, across the 4,096-epoch chunks; each stays in place.
  EpochLog log;
  std::vector<EstimationEpoch> piece;
  int64_t next = 0;
  std::vector<const EstimationEpoch*> addresses;
  for (size_t n : {1, 4095, 1, 5000, 3, 8192, 700}) {
    piece.assign(n, EstimationEpoch{});
    for (EstimationEpoch& e : piece) e.t_ns = next++;
    log.Append(piece);
    addresses.push_back(&log[0]);
  }
  ASSERT_EQ(log.size(), static_cast<size_t>(next));
  for (size_t i = 0; i < log.size(); ++i) ASSERT_EQ(log[i].t_ns, static_cast<int64_t>(i));
  for (const EstimationEpoch* a : addresses) EXPECT_EQ(a, &log[0]);
}

TEST(PaperExperiment, EveryErrorIsBelowTwoThousandthsOfADegree) {
  // Sensors 17, 2285, §4.1: N = 1…5, five repeats, the mean of the five; |error| < 2e-3°.
  for (int n = 1; n <= 5; ++n) {
    for (EstimationMethod m : {EstimationMethod::kCls, EstimationMethod::kMle}) {
      Eigen::Vector3d mean_x = Eigen::Vector3d::Zero(), mean_y = Eigen::Vector3d::Zero();
      for (int repeat = 0; repeat < 5; ++repeat) {
        const SimulationConfig c = PaperExperiment(n, 1000 * n + repeat);
        const Estimate est = *SolveEpochs(SimulateEpochs(c), {.method = m, .noise = c.noise});
        mean_x += EulerError(est.q_sg, c.installation) / 5;
        mean_y += EulerError(est.q_nnp, c.misalignment) / 5;
      }
      EXPECT_LT(mean_x.cwiseAbs().maxCoeff() * kRadToDeg, 2e-3) << "N = " << n;
      EXPECT_LT(mean_y.cwiseAbs().maxCoeff() * kRadToDeg, 2e-3) << "N = " << n;
    }
  }
}

struct MonteCarloResult {
  Eigen::Matrix<double, 6, 1> rms = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> mean_sigma = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> crlb = Eigen::Matrix<double, 6, 1>::Zero();
};

MonteCarloResult MonteCarlo(SimulationConfig c, EstimationMethod method, int trials) {
  MonteCarloResult r;
  std::vector<EstimationEpoch> truth_epochs;
  SimulateEpochs(c, &truth_epochs);
  const CramerRaoBound crlb = ComputeCramerRaoBound(truth_epochs, QuaternionFromEuler(c.installation),
                                                    QuaternionFromEuler(c.misalignment), c.noise);
  r.crlb << crlb.x_euler_sigma_rad, crlb.y_euler_sigma_rad;
  for (int t = 0; t < trials; ++t) {
    c.seed = 5000 + t;
    const Estimate est = *SolveEpochs(SimulateEpochs(c), {.method = method, .noise = c.noise});
    Eigen::Matrix<double, 6, 1> err;
    err << EulerError(est.q_sg, c.installation), EulerError(est.q_nnp, c.misalignment);
    r.rms += err.cwiseAbs2() / trials;
    Eigen::Matrix<double, 6, 1> sigma;
    sigma << est.x_euler_sigma_rad, est.y_euler_sigma_rad;
    r.mean_sigma += sigma / trials;
  }
  r.rms = r.rms.cwiseSqrt();
  for (int i = 0; i < 6; ++i) {
    std::printf("  angle %d: RMS %.4f\"  CRLB %.4f\"  ratio %.3f  reported sigma %.4f\"\n", i, r.rms[i] * kRadToArcsec,
                r.crlb[i] * kRadToArcsec, r.rms[i] / r.crlb[i], r.mean_sigma[i] * kRadToArcsec);
  }
  return r;
}

TEST(MonteCarlo, BothMethodsReachTheCramerRaoBoundWithThePapersNoise) {
  // 100 seeded trials, N = 1: RMS ≤ 1.15 × CRLB, reported σ within 15% of the Monte Carlo RMS.
  for (EstimationMethod m : {EstimationMethod::kMle, EstimationMethod::kCls}) {
    std::printf("%s, paper noise N = 1:\n", m == EstimationMethod::kMle ? "MLE" : "CLS");
    const MonteCarloResult r = MonteCarlo(PaperExperiment(1, 0), m, 100);
    for (int i = 0; i < 6; ++i) {
      EXPECT_LE(r.rms[i], 1.15 * r.crlb[i]) << "angle " << i;
      EXPECT_NEAR(r.mean_sigma[i] / r.rms[i], 1.0, kReportedSigmaRelative) << "angle " << i;
    }
  }
}

TEST(MonteCarlo, MleReachesTheBoundWithAnAnisotropicTrackerAndCLSLosesSome) {
  SimulationConfig c = PaperExperiment(1, 0);
  c.noise.ihdst_cross_rad = 1 * kArcsecToRad;
  c.noise.ihdst_about_rad = 10 * kArcsecToRad;
  c.noise.ins_euler_rad = Eigen::Vector3d::Constant(0.001 * kDegToRad);
  std::printf("MLE, tracker 1\"/10\", INS 0.001 deg:\n");
  const MonteCarloResult mle = MonteCarlo(c, EstimationMethod::kMle, 100);
  std::printf("CLS, tracker 1\"/10\", INS 0.001 deg:\n");
  const MonteCarloResult cls = MonteCarlo(c, EstimationMethod::kCls, 100);
  double worst_cls_loss = 0;
  for (int i = 0; i < 6; ++i) {
    EXPECT_LE(mle.rms[i], 1.1 * mle.crlb[i]) << "angle " << i;
    worst_cls_loss = std::max(worst_cls_loss, cls.rms[i] / cls.crlb[i]);
  }
  std::printf("CLS loss against the bound: up to %.2fx\n", worst_cls_loss);
  EXPECT_GT(worst_cls_loss, 1.1);  // the unweighted method does lose here (docs/accuracy.md)
}

TEST(Observability, ConstantAttitudeAndYawOnlyAreNotObservableAndDitherIsNotOk) {
  for (SimProfile p : {SimProfile::kConstant, SimProfile::kYawOnly, SimProfile::kDither}) {
    for (EstimationMethod m : {EstimationMethod::kCls, EstimationMethod::kMle}) {
      SimulationConfig c = PaperExperiment(1, 21);
      c.profile = p;
      const Estimate est = *SolveEpochs(SimulateEpochs(c), {.method = m, .noise = c.noise});
      SCOPED_TRACE(std::string(SimProfileName(p)));
      if (p == SimProfile::kDither) {
        EXPECT_NE(est.observability, Observability::kOk);
      } else {
        EXPECT_EQ(est.observability, Observability::kNotObservable);
      }
    }
  }
  SimulationConfig c = PaperExperiment(1, 21);
  EXPECT_EQ(SolveEpochs(SimulateEpochs(c), {.noise = c.noise})->observability, Observability::kOk);
}

TEST(TimeOffset, A10msOffsetIsEstimatedTo0p2msAndLeavesNoBias) {
  SimulationConfig c = PaperExperiment(1, 31);
  c.ins_time_offset_s = 0.010;
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const Estimate ignored = *SolveEpochs(epochs, {.noise = c.noise});
  const Estimate est = *SolveEpochs(epochs, {.noise = c.noise, .estimate_time_offset = true});
  std::printf("tau = %.6f ms (sigma %.4f ms); bias without: X %.1f\" Y %.1f\"\n", est.time_offset_s * 1e3,
              est.time_offset_sigma_s * 1e3, EulerError(ignored.q_sg, c.installation).norm() * kRadToArcsec,
              EulerError(ignored.q_nnp, c.misalignment).norm() * kRadToArcsec);
  EXPECT_NEAR(est.time_offset_s, 0.010, kTimeOffsetToleranceS);
  const Eigen::Vector3d ex = EulerError(est.q_sg, c.installation), ey = EulerError(est.q_nnp, c.misalignment);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(ex[i]), 3 * est.x_euler_sigma_rad[i]) << i;
    EXPECT_LT(std::abs(ey[i]), 3 * est.y_euler_sigma_rad[i]) << i;
  }
}

TEST(Outliers, TwoPercentGrossTrackerOutliersAreFlaggedAndDoNotBias) {
  SimulationConfig c = PaperExperiment(1, 41);
  c.outlier_fraction = 0.02;
  c.outlier_deg = 0.3;
  // Regenerate with the same seed to know which epochs were made outliers.
  std::vector<EstimationEpoch> clean;
  SimulationConfig no_outliers = c;
  no_outliers.outlier_fraction = 0;
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const std::vector<EstimationEpoch> reference = SimulateEpochs(no_outliers);
  std::vector<bool> truth(epochs.size());
  int64_t n_outliers = 0;
  for (size_t i = 0; i < epochs.size(); ++i) {
    truth[i] = AngleBetween(epochs[i].q_ns, reference[i].q_ns) > 0.1 * kDegToRad;
    n_outliers += truth[i];
  }
  ASSERT_GT(n_outliers, 100);
  for (EstimationMethod m : {EstimationMethod::kMle, EstimationMethod::kCls}) {
    DecouplingEstimator estimator({.method = m, .noise = c.noise});
    estimator.AddEpochs(epochs);
    const Estimate est = *estimator.Solve();
    int64_t caught = 0, false_flags = 0;
    for (size_t i = 0; i < epochs.size(); ++i) {
      caught += truth[i] && estimator.outlier_flags()[i];
      false_flags += !truth[i] && estimator.outlier_flags()[i];
    }
    std::printf("method %d: %lld of %lld outliers flagged, %lld false flags of %zu\n", static_cast<int>(m),
                (long long)caught, (long long)n_outliers, (long long)false_flags, epochs.size());
    EXPECT_GE(caught, 0.95 * n_outliers);
    EXPECT_LE(false_flags, 0.005 * (epochs.size() - n_outliers));
    EXPECT_EQ(est.outliers, caught + false_flags);
    const Eigen::Vector3d ex = EulerError(est.q_sg, c.installation), ey = EulerError(est.q_nnp, c.misalignment);
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(std::abs(ex[i]), 3 * est.x_euler_sigma_rad[i]) << i;
      EXPECT_LT(std::abs(ey[i]), 3 * est.y_euler_sigma_rad[i]) << i;
    }
  }
}

}  // namespace
}  // namespace starref
