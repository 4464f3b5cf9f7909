// Tests of the observability advice: on covariances built with a known weakest direction, and on
// simulated flights whose motion leaves one out (yaw-only turns, a flight that only pitches, a
// constant attitude) against the physics of e ≈ −δx + C_n^g·δy.
#include "core/observability_advice.h"

#include <cmath>
#include <random>

#include "core/estimation.h"
#include "core/sim.h"
#include "core/units.h"
#include "gtest/gtest.h"

namespace starref {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// A covariance of 1″² in every direction but `weak`, which has `sigma_rad`.
Matrix6d CovarianceWithWeak(Vector6d weak, double sigma_rad) {
  weak.normalize();
  const double small = std::pow(kArcsecToRad, 2);
  return small * Matrix6d::Identity() + (sigma_rad * sigma_rad - small) * weak * weak.transpose();
}

Estimate SolvedFlight(SimProfile profile) {
  SimulationConfig c = PaperExperiment(1, 5);
  c.profile = profile;
  DecouplingEstimator estimator({.noise = c.noise});
  estimator.AddEpochs(SimulateEpochs(c));
  return *estimator.Solve();
}

WeakestDirection Describe(const Estimate& e) {
  return DescribeWeakestDirection(e.covariance.block<6, 6>(0, 0), e.observability);
}

TEST(WeakestDirection, NamesACommonRotationByItsBodyAxis) {
  Vector6d common_yaw;
  common_yaw << 0, 0, 1, 0, 0, 1;
  const WeakestDirection yaw =
      DescribeWeakestDirection(CovarianceWithWeak(common_yaw, 2 * kDegToRad), Observability::kNotObservable);
  EXPECT_EQ(yaw.name, "the common yaw of X and Y");
  EXPECT_EQ(yaw.advice, "fly a bank or a pitch manoeuvre");
  EXPECT_NEAR(yaw.sigma_rad, 2 * kDegToRad, 1e-12);

  Vector6d common_pitch;
  common_pitch << 0, 1, 0, -0.64, 0.77, 0;  // δy along the horizontal axis the body's y points to
  const WeakestDirection pitch =
      DescribeWeakestDirection(CovarianceWithWeak(common_pitch, 0.5 * kDegToRad), Observability::kWeak);
  EXPECT_EQ(pitch.name, "the common pitch of X and Y");
  EXPECT_EQ(pitch.advice, "fly a banked turn or a roll manoeuvre");
}

TEST(WeakestDirection, AnUnknownDirectionIsCappedAndAWellDeterminedOneNeedsNothing) {
  Vector6d roll_of_x;
  roll_of_x << 1, 0, 0, 0, 0, 0;
  const WeakestDirection huge =
      DescribeWeakestDirection(CovarianceWithWeak(roll_of_x, 1e5), Observability::kNotObservable);
  EXPECT_EQ(huge.sigma_rad, kPi);
  EXPECT_EQ(huge.name, "the roll of X (the installation)");
  const WeakestDirection fine =
      DescribeWeakestDirection(CovarianceWithWeak(roll_of_x, 3 * kArcsecToRad), Observability::kOk);
  EXPECT_EQ(fine.advice, "none: the motion determines X and Y");
  EXPECT_NEAR(fine.sigma_rad, 3 * kArcsecToRad, 1e-15);
}

TEST(WeakestDirection, YawOnlyTurnsLeaveTheCommonYawAboutTheVertical) {
  const Estimate e = SolvedFlight(SimProfile::kYawOnly);
  ASSERT_EQ(e.observability, Observability::kNotObservable);
  const WeakestDirection w = Describe(e);
  EXPECT_EQ(w.name, "the common yaw of X and Y");
  EXPECT_EQ(w.advice, "fly a bank or a pitch manoeuvre");
  EXPECT_GT(w.sigma_rad, 0.1 * kDegToRad);  // past OK's bound (the track's own turn of n bounds it)
  // Level flight: the invisible pair is δx along the body's z and δy along the local vertical,
  // in equal parts (δx = C_n^g δy).
  EXPECT_GT(std::abs(w.direction[2]), 0.7);
  EXPECT_GT(std::abs(w.direction[5]), 0.7);
  EXPECT_NEAR(w.direction[2], w.direction[5], 0.02);
}

TEST(WeakestDirection, AFlightThatOnlyPitchesLeavesTheCommonPitch) {
  const Estimate e = SolvedFlight(SimProfile::kPitchOnly);
  ASSERT_NE(e.observability, Observability::kOk);
  const WeakestDirection w = Describe(e);
  EXPECT_EQ(w.name, "the common pitch of X and Y");
  EXPECT_EQ(w.advice, "fly a banked turn or a roll manoeuvre");
  // Heading 40°, wings level: the body's y axis is (−sin 40°, cos 40°, 0) in NED.
  const Eigen::Vector3d y_body_in_ned(-std::sin(40 * kDegToRad), std::cos(40 * kDegToRad), 0);
  const Eigen::Vector3d dy = w.direction.tail<3>().normalized();
  EXPECT_GT(std::abs(dy.dot(y_body_in_ned)), 0.999);
}

TEST(WeakestDirection, AConstantAttitudeLeavesEveryCommonRotation) {
  const Estimate e = SolvedFlight(SimProfile::kConstant);
  ASSERT_EQ(e.observability, Observability::kNotObservable);
  const WeakestDirection w = Describe(e);
  EXPECT_EQ(w.name, "the common rotation of X and Y about every axis");
  EXPECT_EQ(w.advice, "the attitude hardly changes: fly banked turns and pitch manoeuvres");
}

TEST(WeakestDirection, TheAircraftProfileNeedsNothingAndNoCombinationIsLessDetermined) {
  const Estimate e = SolvedFlight(SimProfile::kAircraft);
  ASSERT_EQ(e.observability, Observability::kOk);
  const WeakestDirection w = Describe(e);
  EXPECT_EQ(w.advice, "none: the motion determines X and Y");
  EXPECT_LT(w.sigma_rad, 0.1 * kDegToRad);
  // The direction given is the least determined: its variance is σ², and no other combination of
  // the six angles (2,000 random ones) has more. Another eigenvector would fail the second.
  const Matrix6d p = e.covariance.block<6, 6>(0, 0);
  EXPECT_NEAR(w.direction.dot(p * w.direction), w.sigma_rad * w.sigma_rad, 1e-9 * w.sigma_rad * w.sigma_rad);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n;
  for (int k = 0; k < 2000; ++k) {
    Vector6d u;
    for (int i = 0; i < 6; ++i) u[i] = n(rng);
    u.normalize();
    EXPECT_LE(u.dot(p * u), w.sigma_rad * w.sigma_rad * (1 + 1e-9)) << k;
  }
}

}  // namespace
}  // namespace starref
