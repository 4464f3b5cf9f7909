// Tests of core/assessment and core/noise_model against independent computations.
#include "core/assessment.h"

#include <algorithm>
#include <numeric>
#include <random>

#include "core/noise_model.h"
#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::kAlgebraToleranceRad;

// Statistics of 1001 values of ~0.01 rad summed in another order: rounding, ~1e-17 rad.
constexpr double kSummaryToleranceRad = 1e-15;
// The 0.01° roll error read back in degrees from the compensated chain: rounding only.
constexpr double kRollErrorToleranceDeg = 1e-12;
// The axes the 0.01° roll error leaves at zero: a few ulp of the unit quaternion products.
constexpr double kOffAxisToleranceRad = 1e-15;
// Central differences with h = 1e-7: truncation ~h² = 1e-14, rounding ~ε/h = 1e-9; a margin of 100.
constexpr double kNumericalDerivativeTolerance = 1e-7;
// At zero attitude the Euler-rate matrix is the identity: only rounding of σ² ≈ 3e-8 rad² (ulp 7e-24).
constexpr double kCovarianceToleranceRad2 = 1e-20;

TEST(SummarizeAxis, MatchesADirectComputation) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.002, 0.01);
  std::vector<double> v(1001);
  for (double& x : v) x = n(rng);
  const AxisStatistics s = SummarizeAxis(v);
  const double mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  double ss = 0, sq = 0;
  for (double x : v) {
    ss += (x - mean) * (x - mean);
    sq += x * x;
  }
  std::vector<double> a(v.size());
  std::transform(v.begin(), v.end(), a.begin(), [](double x) { return std::abs(x); });
  std::sort(a.begin(), a.end());
  EXPECT_EQ(s.count, 1001);
  EXPECT_NEAR(s.mean, mean, kSummaryToleranceRad);
  EXPECT_NEAR(s.std, std::sqrt(ss / 1000), kSummaryToleranceRad);
  EXPECT_NEAR(s.rms, std::sqrt(sq / 1001), kSummaryToleranceRad);
  EXPECT_EQ(s.max_abs, a.back());
  EXPECT_EQ(*s.p50_abs, a[500]);  // 1001 values: rank 500 exactly
  EXPECT_NEAR(*s.p95_abs, a[950], kSummaryToleranceRad);
  EXPECT_NEAR(*s.p99_abs, a[990], kSummaryToleranceRad);
  // Interpolation between order statistics: the median of {1, 2, 3, 4} is 2.5.
  EXPECT_DOUBLE_EQ(*SummarizeAxis(std::vector<double>{4, -1, 3, 2}).p50_abs, 2.5);
  EXPECT_EQ(SummarizeAxis(std::vector<double>{}).count, 0);
}

TEST(ComputeEpochError, IsZeroAfterCompensationForExactDataAndTheErrorsBefore) {
  const Eigen::Quaterniond q_sg = QuaternionFromEuler({0.4 * kDegToRad, -0.1 * kDegToRad, 0.3 * kDegToRad});
  const Eigen::Quaterniond q_nnp = QuaternionFromEuler({-0.08 * kDegToRad, 0.4 * kDegToRad, 0.29 * kDegToRad});
  const Eigen::Quaterniond truth = QuaternionFromEuler({0.3, 0.1, 2.0});  // C_g^n
  const Eigen::Quaterniond q_ns = truth * q_sg.conjugate();
  // The INS is off by 0.01° in roll on top of its misalignment.
  const Eigen::Quaterniond q_npg = q_nnp.conjugate() * truth * ExpSo3({0.01 * kDegToRad, 0, 0});
  const EpochError e = ComputeEpochError(7, q_ns, q_npg, q_sg, q_nnp);
  EXPECT_NEAR(e.rotation_after.x() * kRadToDeg, 0.01, kRollErrorToleranceDeg);
  EXPECT_NEAR(e.rotation_after.tail<2>().norm(), 0, kOffAxisToleranceRad);
  // Euler differences after compensation: those of truth·Exp(0.01° x) against truth.
  const EulerZyx m = EulerFromQuaternion(truth * ExpSo3({0.01 * kDegToRad, 0, 0})), r = EulerFromQuaternion(truth);
  EXPECT_NEAR(e.after.roll, m.roll - r.roll, kAlgebraToleranceRad);
  EXPECT_NEAR(e.after.pitch, m.pitch - r.pitch, kAlgebraToleranceRad);
  EXPECT_NEAR(e.after.yaw, m.yaw - r.yaw, kAlgebraToleranceRad);
  // Before compensation: the rotation Aᵀ B = X Tᵀ Yᵀ T E, here with rotation matrices.
  const Eigen::Matrix3d chain = q_sg.toRotationMatrix() * truth.toRotationMatrix().transpose() *
                                q_nnp.toRotationMatrix().transpose() * truth.toRotationMatrix() *
                                ExpSo3({0.01 * kDegToRad, 0, 0}).toRotationMatrix();
  const Eigen::AngleAxisd aa(chain);
  EXPECT_NEAR((e.rotation_before - aa.angle() * aa.axis()).norm(), 0, kAlgebraToleranceRad);
  EXPECT_EQ(e.t_ns, 7);
}

TEST(NoiseModel, EulerRateMatrixMatchesNumericalDifferentiation) {
  for (const EulerZyx& e : {EulerZyx{0.3, 0.2, 1.0}, EulerZyx{-2.0, 1.4, -0.5}, EulerZyx{0, 0, 0}}) {
    const Eigen::Matrix3d m = EulerRatesToBodyRate(e.roll, e.pitch);
    const double h = 1e-7;
    for (int k = 0; k < 3; ++k) {
      EulerZyx p = e, q = e;
      double* pp[] = {&p.roll, &p.pitch, &p.yaw};
      double* qq[] = {&q.roll, &q.pitch, &q.yaw};
      *pp[k] += h;
      *qq[k] -= h;
      const Eigen::Vector3d w = LogSo3(QuaternionFromEuler(q).conjugate() * QuaternionFromEuler(p)) / (2 * h);
      EXPECT_NEAR((w - m.col(k)).norm(), 0, kNumericalDerivativeTolerance) << k;
    }
  }
  // At zero attitude the INS covariance is diag(σ²).
  const NoiseModel n = NoiseModel::Default();
  EXPECT_NEAR(
      (n.InsCovariance(0, 0) - Eigen::Vector3d(n.ins_euler_rad.cwiseAbs2()).asDiagonal().toDenseMatrix()).norm(), 0,
      kCovarianceToleranceRad2);
  EXPECT_THAT(n.Validate(), IsOk());
  NoiseModel bad = n;
  bad.ihdst_about_rad = 0;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace starref
