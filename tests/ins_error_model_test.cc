// Tests of the INS error model's pieces: the text form, the likelihood of the slow error against a
// dense generalised-least-squares computation, its fit, the block filter against the dense normal
// equations, and the simulator's realisation. Seeded, never from the clock.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "Eigen/Cholesky"
#include "Eigen/Dense"
#include "core/correlated_estimation.h"
#include "core/ins_characterization.h"
#include "core/ins_error_fit.h"
#include "core/ins_error_model.h"
#include "core/sim.h"
#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;

// Two computations of one Gaussian log-likelihood, by a filter and by a dense factorisation,
// agree to rounding (sums of a few hundred terms of order one).
constexpr double kLikelihoodTolerance = 1e-6;
// The filter and the dense normal equations solve the same linear problem; their answers agree to
// the filter's conditioning (its prior on the constants is 1e-6 of the data's information).
constexpr double kFilterRelative = 1e-6;

TEST(InsErrorModelText, ParsesEveryFormAndFormatsItBack) {
  ASSERT_THAT(ParseInsErrorModel("auto"), IsOk());
  EXPECT_EQ(ParseInsErrorModel("auto")->kind, InsErrorModelKind::kAuto);
  EXPECT_EQ(ParseInsErrorModel("")->kind, InsErrorModelKind::kAuto);
  EXPECT_EQ(ParseInsErrorModel("none")->kind, InsErrorModelKind::kNone);
  const absl::StatusOr<InsErrorModel> gm = ParseInsErrorModel("gm:0.01/600,schuler:0.008");
  ASSERT_THAT(gm, IsOk());
  EXPECT_EQ(gm->kind, InsErrorModelKind::kFixed);
  EXPECT_DOUBLE_EQ(gm->gm_sigma_rad[2], 0.01 * kDegToRad);
  EXPECT_DOUBLE_EQ(gm->gm_tau_s[0], 600);
  EXPECT_DOUBLE_EQ(gm->schuler_amplitude_rad[1], 0.008 * kDegToRad);
  EXPECT_EQ(FormatInsErrorModel(*gm), "gm:0.01/600,schuler:0.008");
  EXPECT_EQ(FormatInsErrorModel(*ParseInsErrorModel("gm:0.02/1200")), "gm:0.02/1200");
}

TEST(InsErrorModelText, RefusesWhatIsNotTheSyntaxAndSaysWhichPart) {
  for (const char* bad : {"gm", "gm:0.01", "gm:0.01/", "gm:x/600", "gauss:0.01/600", "gm:0.01/600,sch:1",
                          "gm:0.01/600,schuler:0.008,x", "gm:-1/600", "gm:0.01/5", "gm:0.01/600,schuler:1"}) {
    const absl::StatusOr<InsErrorModel> m = ParseInsErrorModel(bad);
    EXPECT_THAT(m, StatusIs(absl::StatusCode::kInvalidArgument, ::testing::_)) << bad;
    if (!m.ok()) {
      EXPECT_NE(m.status().message().find(bad), std::string::npos) << m.status().message();
      EXPECT_NE(m.status().message().find("gm:SIGMA_DEG/TAU_S"), std::string::npos) << m.status().message();
    }
  }
}

// The REML log-likelihood of z = 1 c + m + s + w with c diffuse, from the dense covariance.
double DenseLogLikelihood(const std::vector<BlockMean>& series, const SlowErrorParameters& p) {
  const int n = static_cast<int>(series.size());
  Eigen::MatrixXd c(n, n);
  const double omega = 2 * kPi / kSchulerPeriodS;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double dt = std::abs(series[i].t_s - series[j].t_s);
      c(i, j) = p.gm_sigma_rad * p.gm_sigma_rad * std::exp(-dt / p.gm_tau_s) +
                p.schuler_amplitude_rad * p.schuler_amplitude_rad / 2 * std::cos(omega * dt) +
                (i == j ? series[i].var_rad2 : 0.0);
    }
  }
  // In arcseconds, as the filter works: the likelihood of a density depends on its units.
  c /= kArcsecToRad * kArcsecToRad;
  Eigen::VectorXd z(n);
  for (int i = 0; i < n; ++i) z[i] = series[i].z_rad / kArcsecToRad;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(c);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(n);
  const Eigen::VectorXd ci_one = ldlt.solve(ones), ci_z = ldlt.solve(z);
  const double one_c_one = ones.dot(ci_one), mean = ones.dot(ci_z) / one_c_one;
  const Eigen::VectorXd r = z - mean * ones;
  const double log_det = ldlt.vectorD().array().log().sum();
  return -0.5 * ((n - 1) * std::log(2 * kPi) + log_det + std::log(one_c_one) + r.dot(ldlt.solve(r)));
}

std::vector<BlockMean> GaussMarkovSeries(int n, double dt_s, double sigma_rad, double tau_s, double white_rad,
                                         uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<BlockMean> out;
  double m = sigma_rad * g(rng);
  const double phi = std::exp(-dt_s / tau_s);
  for (int k = 0; k < n; ++k) {
    out.push_back({k * dt_s, 40 * kArcsecToRad + m + white_rad * g(rng), white_rad * white_rad});
    m = phi * m + sigma_rad * std::sqrt(1 - phi * phi) * g(rng);
  }
  return out;
}

TEST(SlowErrorLikelihood, EqualsTheDenseRemlLikelihood) {
  std::vector<BlockMean> series = GaussMarkovSeries(80, 2.5, 30 * kArcsecToRad, 120, 3 * kArcsecToRad, 5);
  series[17].t_s += 0.7;  // an uneven spacing
  for (const SlowErrorParameters& p :
       {SlowErrorParameters{0, 600, 0}, SlowErrorParameters{30 * kArcsecToRad, 120, 0},
        SlowErrorParameters{10 * kArcsecToRad, 2000, 25 * kArcsecToRad}}) {
    EXPECT_NEAR(SlowErrorLogLikelihood(series, p), DenseLogLikelihood(series, p), kLikelihoodTolerance)
        << p.gm_sigma_rad << " " << p.gm_tau_s << " " << p.schuler_amplitude_rad;
  }
}

TEST(SlowErrorFit, FindsAGaussMarkovProcessWithinItsSigmaAndNoneInWhiteNoise) {
  // 3,600 one-second means of an hour: σ = 36″ (0.01°), τ = 600 s, white 1.5″ a mean. One hour is
  // six correlation times: σ and τ are each uncertain by tens of per cent (σ²/τ far less), and
  // their reported σ (of ln σ and ln τ, carried to the values) must say so: over 20 seeds at most
  // two may fall beyond 3σ.
  int beyond = 0;
  for (uint64_t seed = 11; seed < 31; ++seed) {
    const std::vector<BlockMean> gm = GaussMarkovSeries(3600, 1, 36 * kArcsecToRad, 600, 1.5 * kArcsecToRad, seed);
    const AxisFit fit = FitSlowError(gm, /*schuler=*/false);
    ASSERT_TRUE(fit.significant) << seed;
    EXPECT_FALSE(fit.sigma_at_bound || fit.tau_at_bound) << seed;
    ASSERT_TRUE(std::isfinite(fit.gm_sigma_sigma_rad) && std::isfinite(fit.gm_tau_sigma_s)) << seed;
    // The σ are of the logarithms (the fit's own scale) carried to the values: compare there.
    const double z_sigma = std::log(fit.parameters.gm_sigma_rad / (36 * kArcsecToRad)) /
                           (fit.gm_sigma_sigma_rad / fit.parameters.gm_sigma_rad);
    const double z_tau = std::log(fit.parameters.gm_tau_s / 600) / (fit.gm_tau_sigma_s / fit.parameters.gm_tau_s);
    std::printf("seed %d: sigma %.1f'' +- %.1f, tau %.0f +- %.0f s\n", static_cast<int>(seed),
                fit.parameters.gm_sigma_rad / kArcsecToRad, fit.gm_sigma_sigma_rad / kArcsecToRad,
                fit.parameters.gm_tau_s, fit.gm_tau_sigma_s);
    beyond += std::abs(z_sigma) > 3 || std::abs(z_tau) > 3;
  }
  EXPECT_LE(beyond, 2);

  const std::vector<BlockMean> white = GaussMarkovSeries(3600, 1, 0, 600, 1.5 * kArcsecToRad, 12);
  const AxisFit none = FitSlowError(white, /*schuler=*/true);
  EXPECT_FALSE(none.significant);
  EXPECT_EQ(none.parameters.gm_sigma_rad, 0);
  EXPECT_EQ(none.parameters.schuler_amplitude_rad, 0);
}

// Blocks of a made-up geometry: residuals of constants plus a process, each block's normal
// equations of a few epochs at random attitudes.
std::vector<ResidualBlock> RandomBlocks(int k, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<ResidualBlock> blocks(k);
  for (int b = 0; b < k; ++b) {
    ResidualBlock& r = blocks[b];
    r.t_s = b * 1.0 + (b % 3) * 0.2;
    for (int e = 0; e < 4; ++e) {
      const Eigen::Matrix3d ryb = ExpSo3(Eigen::Vector3d(g(rng), g(rng), g(rng))).toRotationMatrix();
      Eigen::Matrix<double, 3, 7> j;
      j << -Eigen::Matrix3d::Identity(), ryb.transpose(), Eigen::Vector3d(g(rng), g(rng), g(rng)) * 0.05;
      const Eigen::Matrix3d w = Eigen::Matrix3d::Identity() / std::pow(5 * kArcsecToRad, 2);
      const Eigen::Vector3d e3 = Eigen::Vector3d(g(rng), g(rng), g(rng)) * 5 * kArcsecToRad;
      r.h += j.transpose() * w * j;
      r.g += j.transpose() * w * e3;
      ++r.count;
    }
  }
  return blocks;
}

TEST(FilterConstants, EqualsTheDenseNormalEquationsWithTheProcessPrior) {
  const std::vector<ResidualBlock> blocks = RandomBlocks(25, 3);
  InsErrorModel model = InsErrorModel::Fixed(20 * kArcsecToRad, 30, 0);
  model.gm_sigma_rad[2] = 0;  // no process on the heading
  const ConstantsSolution filtered = FilterConstants(blocks, 6, model);
  // Unknowns: the 6 constants, then ψ_north and ψ_east per block.
  const int k = static_cast<int>(blocks.size()), n = 6 + 2 * k;
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (int b = 0; b < k; ++b) {
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(6, n);
    m.leftCols(6).setIdentity();
    m(3, 6 + 2 * b) = 1;
    m(4, 6 + 2 * b + 1) = 1;
    h += m.transpose() * blocks[b].h.topLeftCorner<6, 6>() * m;
    g += m.transpose() * blocks[b].g.head<6>();
  }
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::MatrixXd c(k, k);
    for (int a = 0; a < k; ++a)
      for (int b = 0; b < k; ++b)
        c(a, b) = std::pow(20 * kArcsecToRad, 2) * std::exp(-std::abs(blocks[a].t_s - blocks[b].t_s) / 30);
    const Eigen::MatrixXd ci = c.inverse();
    for (int a = 0; a < k; ++a)
      for (int b = 0; b < k; ++b) h(6 + 2 * a + axis, 6 + 2 * b + axis) += ci(a, b);
  }
  const Eigen::MatrixXd cov = h.inverse();
  const Eigen::VectorXd delta = -cov * g;
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(filtered.delta[i], delta[i], kFilterRelative * delta.head(6).cwiseAbs().maxCoeff()) << i;
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(filtered.covariance(i, j), cov(i, j), kFilterRelative * cov.diagonal().head(6).maxCoeff())
          << i << "," << j;
    }
  }
}

TEST(FilterConstants, WithoutAProcessIsTheWhiteGaussNewtonStep) {
  const std::vector<ResidualBlock> blocks = RandomBlocks(10, 4);
  const ConstantsSolution filtered = FilterConstants(blocks, 7, InsErrorModel::None());
  Eigen::Matrix<double, 7, 7> h = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> g = Eigen::Matrix<double, 7, 1>::Zero();
  for (const ResidualBlock& b : blocks) h += b.h, g += b.g;
  const Eigen::Matrix<double, 7, 1> delta = -h.inverse() * g;
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(filtered.delta[i], delta[i], kFilterRelative * delta.cwiseAbs().maxCoeff());
}

TEST(InsErrorRealisation, HasTheModelsSpreadCorrelationAndAmplitude) {
  // 40 hours with τ = 60 s: 2,400 correlation times, so the sample σ is within a few per cent.
  const InsErrorModel gm = InsErrorModel::Fixed(0.01 * kDegToRad, 60, 0);
  const InsErrorRealisation psi(gm, 144000, 21);
  double sum2 = 0, lag = 0;
  int n = 0;
  for (double t = 0; t + 60 < 144000; t += 7) {
    const Eigen::Vector3d a = psi.At(t), b = psi.At(t + 60);
    sum2 += a.squaredNorm() / 3;
    lag += a.dot(b) / 3;
    ++n;
  }
  const double sigma = std::sqrt(sum2 / n);
  EXPECT_NEAR(sigma / (0.01 * kDegToRad), 1, 0.05);
  EXPECT_NEAR(lag / sum2, std::exp(-1.0), 0.05);
  // A Schuler oscillation alone: a sinusoid of the amplitude on both tilt axes, none on the heading.
  const InsErrorRealisation schuler(InsErrorModel::Fixed(0, 600, 0.008 * kDegToRad), kSchulerPeriodS, 22);
  double max_north = 0, max_heading = 0;
  for (double t = 0; t < kSchulerPeriodS; t += 1) {
    max_north = std::max(max_north, std::abs(schuler.At(t)[0]));
    max_heading = std::max(max_heading, std::abs(schuler.At(t)[2]));
  }
  EXPECT_NEAR(max_north / (0.008 * kDegToRad), 1, 1e-4);
  EXPECT_EQ(max_heading, 0);
}

TEST(InsErrorRealisation, EntersTheInsAttitudeAsANavigationFrameMisalignment) {
  SimulationConfig c = PaperExperiment(1, 31);
  c.duration_s = 60;
  c.ins_error = InsErrorModel::Fixed(0.05 * kDegToRad, 100, 0.02 * kDegToRad);
  c.noise_free = true;
  std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const InsErrorRealisation psi(c.ins_error, c.duration_s + 1, c.seed);
  const Eigen::Quaterniond x = QuaternionFromEuler(c.installation), y = QuaternionFromEuler(c.misalignment);
  for (size_t i = 0; i < epochs.size(); i += 97) {
    // A X = Exp(ψ) Y B: the residual at the true X and Y, in n, is −ψ.
    Eigen::Matrix3d r_yb;
    const Eigen::Vector3d e = EpochResidual(epochs[i], x, y, 0, &r_yb);
    const Eigen::Vector3d expected = -psi.At(static_cast<double>(epochs[i].t_ns - c.start.ns) * 1e-9);
    EXPECT_LT((r_yb * e - expected).norm(), 1e-3 * expected.norm() + 1e-12) << i;
  }
}

TEST(AllanDeviation, OfWhiteNoiseFallsAsOneOverTheRootOfTheAveragingCount) {
  std::mt19937_64 rng(41);
  std::normal_distribution<double> g(0, 1);
  std::vector<float> values(200000);
  for (float& v : values) v = static_cast<float>(g(rng));
  std::vector<int> m;
  const std::vector<double> adev = OverlappingAllanDeviation(values, &m);
  ASSERT_GE(m.size(), 10u);
  for (size_t k = 0; k < 8; ++k) EXPECT_NEAR(adev[k] * std::sqrt(m[k]), 1, 0.05) << m[k];
  EXPECT_NEAR(EffectiveSampleCount(values, 0.04) / values.size(), 1, 1e-9);
}

TEST(InsSpec, ParsesItsSyntaxAndJudgesWithTheConfidenceOfTheRms) {
  const absl::StatusOr<InsSpec> spec = ParseInsSpec("heading=0.1,tilt=0.05,level=95%");
  ASSERT_THAT(spec, IsOk());
  EXPECT_DOUBLE_EQ(spec->heading_rad, 0.1 * kDegToRad);
  EXPECT_TRUE(spec->percent95);
  EXPECT_EQ(FormatInsSpec(*spec), "heading=0.1,tilt=0.05,level=95%");
  for (const char* bad : {"", "heading", "heading=x", "heading=-1", "yaw=0.1", "tilt=0.05,level=2sigma"}) {
    EXPECT_THAT(ParseInsSpec(bad), StatusIs(absl::StatusCode::kInvalidArgument, ::testing::_)) << bad;
  }
  // White values of σ = 0.01: against 0.02 it passes beyond doubt; against 0.0101, 10,000 values
  // put the RMS within σ/√(2N) = 0.707% of σ, so the confidence is Φ(1% / 0.707%) ≈ 0.92.
  std::mt19937_64 rng(42);
  std::normal_distribution<double> g(0, 0.01);
  std::vector<float> values(10000);
  for (float& v : values) v = static_cast<float>(g(rng));
  const InsSpecResult loose = JudgeInsSpecAxis("roll", values, 1.0, 0.02, false);
  EXPECT_TRUE(loose.pass);
  EXPECT_GT(loose.confidence, 0.999999);
  const InsSpecResult tight = JudgeInsSpecAxis("roll", values, 1.0, 0.0101, false);
  const double z = (0.0101 - tight.measured_rad) / (tight.measured_rad / std::sqrt(2.0 * 10000));
  const double normal = 0.5 * std::erfc(-z / std::sqrt(2.0));
  EXPECT_NEAR(tight.pass ? tight.confidence : 1 - tight.confidence, normal, 0.02);
}

// A half-hour flight of the paper's geometry whose INS errs like a navigation-grade unit: white
// 0.002°, Gauss–Markov 0.01° at 600 s, Schuler 0.008°.
SimulationConfig HealthyNavigationGradeFlight(uint64_t seed) {
  SimulationConfig c = PaperExperiment(1, seed);
  c.noise = NoiseModel::Default();
  c.noise.ins_euler_rad = Eigen::Vector3d::Constant(0.002 * kDegToRad);
  c.duration_s = 1800;
  c.ins_error = InsErrorModel::Fixed(0.01 * kDegToRad, 600, 0.008 * kDegToRad);
  return c;
}

absl::StatusOr<Estimate> Solve(const std::vector<EstimationEpoch>& epochs, const NoiseModel& noise,
                               const InsErrorModel& model, std::vector<bool>* outliers = nullptr) {
  DecouplingEstimator est({.noise = noise, .ins_error_model = model});
  est.AddEpochs(epochs);
  absl::StatusOr<Estimate> e = est.Solve();
  if (outliers != nullptr) *outliers = est.outlier_flags();
  return e;
}

TEST(CorrelatedEstimate, GetsXWithinFourSigmaOnAHealthyInsAndRejectsNoneOfItsError) {
  const SimulationConfig c = HealthyNavigationGradeFlight(61);
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const absl::StatusOr<Estimate> e = Solve(epochs, c.noise, InsErrorModel::Auto());
  ASSERT_THAT(e, IsOk());
  ASSERT_TRUE(e->ins_error.has_value());
  EXPECT_TRUE(e->ins_error->used.HasProcess());
  const EulerZyx x = EulerFromQuaternion(e->q_sg);
  const double err[3] = {x.roll - c.installation.roll, x.pitch - c.installation.pitch, x.yaw - c.installation.yaw};
  for (int a = 0; a < 3; ++a) {
    std::printf("X[%d]: error %.2f'', sigma %.2f''\n", a, err[a] * kRadToArcsec,
                e->x_euler_sigma_rad[a] * kRadToArcsec);
    EXPECT_LE(std::abs(err[a]), 4 * e->x_euler_sigma_rad[a]) << a;
    EXPECT_LE(e->x_euler_sigma_rad[a], 5 * kArcsecToRad) << a;
  }
  EXPECT_LE(e->outliers, static_cast<int64_t>(epochs.size() / 100));
  EXPECT_EQ(e->observability, Observability::kOk);
  // Its white level is found, whatever was declared.
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(e->ins_error->white_euler_rad[a] / (0.002 * kDegToRad), 1, 0.05) << a;
  EXPECT_LT(e->ChiSquarePerDof(), 1.5);

  // The same data taken as white noise: the INS's own error is thrown away as outliers.
  const absl::StatusOr<Estimate> white = Solve(epochs, c.noise, InsErrorModel::None());
  ASSERT_THAT(white, IsOk());
  std::printf("as white noise: %lld of %zu epochs rejected\n", static_cast<long long>(white->outliers),
              epochs.size());
  EXPECT_GT(white->outliers, static_cast<int64_t>(epochs.size() / 5));
}

TEST(CorrelatedEstimate, OnWhiteNoiseFindsNoProcessAndGivesTheWhiteEstimate) {
  SimulationConfig c = HealthyNavigationGradeFlight(62);
  c.ins_error = InsErrorModel::None();
  c.duration_s = 600;
  c.outlier_fraction = 0.01;
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const absl::StatusOr<Estimate> fitted = Solve(epochs, c.noise, InsErrorModel::Auto());
  const absl::StatusOr<Estimate> white = Solve(epochs, c.noise, InsErrorModel::None());
  ASSERT_THAT(fitted, IsOk());
  ASSERT_THAT(white, IsOk());
  ASSERT_TRUE(fitted->ins_error.has_value());
  EXPECT_FALSE(fitted->ins_error->used.HasProcess());
  EXPECT_EQ(fitted->outliers, white->outliers);
  EXPECT_GT(white->outliers, 0);
  // The same optimum, reached from the correlated estimate's start rather than from CLS.
  EXPECT_THAT(fitted->q_sg, ::starref::testing::RotationNear(white->q_sg, 1e-12));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(fitted->x_euler_sigma_rad[a] / white->x_euler_sigma_rad[a], 1, 1e-9);
  EXPECT_EQ(fitted->dof, white->dof);
}

TEST(CorrelatedEstimate, DoesNotDependOnEpochOrderOrSigns) {
  SimulationConfig c = HealthyNavigationGradeFlight(63);
  c.duration_s = 600;
  std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  const absl::StatusOr<Estimate> a = Solve(epochs, c.noise, InsErrorModel::Fixed(0.01 * kDegToRad, 600, 0));
  std::mt19937_64 rng(9);
  std::shuffle(epochs.begin(), epochs.end(), rng);
  for (EstimationEpoch& e : epochs) e.q_npg.coeffs() = -e.q_npg.coeffs();
  const absl::StatusOr<Estimate> b = Solve(epochs, c.noise, InsErrorModel::Fixed(0.01 * kDegToRad, 600, 0));
  ASSERT_THAT(a, IsOk());
  ASSERT_THAT(b, IsOk());
  EXPECT_THAT(b->q_sg, ::starref::testing::RotationNear(a->q_sg, 1e-9));
  EXPECT_THAT(b->q_nnp, ::starref::testing::RotationNear(a->q_nnp, 1e-9));
}

TEST(CorrelatedEstimate, RunningEstimatesUseTheModelAndEndNearTheFinalOne) {
  const SimulationConfig c = HealthyNavigationGradeFlight(64);
  const std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  DecouplingEstimator live({.noise = c.noise, .refine_running = true});
  for (size_t i = 0; i < epochs.size(); i += 250) {
    live.AddEpochs(std::span(epochs).subspan(i, std::min<size_t>(250, epochs.size() - i)));
  }
  const absl::StatusOr<Estimate> running = live.RunningEstimate();
  const absl::StatusOr<Estimate> final = Solve(epochs, c.noise, InsErrorModel::Auto());
  ASSERT_THAT(running, IsOk());
  ASSERT_THAT(final, IsOk());
  ASSERT_TRUE(running->ins_error.has_value());
  EXPECT_TRUE(running->ins_error->used.HasProcess());
  EXPECT_LT(running->ChiSquarePerDof(), 1.5);
  EXPECT_EQ(running->observability, Observability::kOk);
  for (int a = 0; a < 3; ++a) {
    // The last second is not yet in the running one, and its model was fitted a doubling ago.
    EXPECT_NEAR(running->x_euler_sigma_rad[a] / final->x_euler_sigma_rad[a], 1, 0.2) << a;
  }
  EXPECT_LT(AngleBetween(running->q_sg, final->q_sg), 0.5 * final->x_euler_sigma_rad.maxCoeff());
}

}  // namespace
}  // namespace starref
