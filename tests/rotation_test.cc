// Tests of core/rotation: unit checks, sign-free comparison, slerp, Z-Y-X Euler angles and the
// SO(3) maps, over named edge cases (identity, 1e-9 rad, π − 1e-8, π, gimbal lock, yaw ±180°).
#include "core/rotation.h"

#include <cmath>
#include <random>
#include <vector>

#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::IsRotation;
using ::starref::testing::kAlgebraToleranceRad;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

// An angle of order 1 rad through a few double operations: a few ulp (an ulp of π is 4.4e-16).
constexpr double kAngleRoundingRad = 1e-15;
// Beyond 1 rad LogSo3's error grows with the angle: the same few ulp, relative.
constexpr double kLogRoundingRelative = 1e-15;
// The cosine between two unit axes that should coincide: a few ulp of 1.
constexpr double kAxisCosineTolerance = 1e-15;
// A 1e-12 rad angle off a generic attitude: the quaternion product's ~1e-17 rad, with a margin of ten.
constexpr double kTinyAngleToleranceRad = 1e-16;
// b is about z and c differs from it about y, so every vector component of the products is
// ~1e-12 rad and rounds relatively: 1e-20 rad is 4e-9 of the 2.4e-12 rad half-arc.
constexpr double kNearlyEqualSlerpToleranceRad = 1e-20;
// Roll and yaw read back at least 1e-3 rad from gimbal lock (and yaw ∓ roll at it) lose accuracy
// as ε / cos θ ≈ 1e-13 rad: a factor of ten.
constexpr double kEulerRoundTripToleranceRad = 1e-12;

Eigen::Quaterniond Flip(const Eigen::Quaterniond& q) { return {-q.w(), -q.x(), -q.y(), -q.z()}; }

// Rz(ψ)·Ry(θ)·Rx(φ) written out element by element (independent of Eigen's AngleAxis).
Eigen::Matrix3d ZyxClosedForm(double roll, double pitch, double yaw) {
  const double cr = std::cos(roll), sr = std::sin(roll), cp = std::cos(pitch), sp = std::sin(pitch), cy = std::cos(yaw),
               sy = std::sin(yaw);
  Eigen::Matrix3d m;
  m << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return m;
}

TEST(NormalizedUnitQuaternion, AcceptsNearUnitAndRefusesTheRestByName) {
  absl::StatusOr<Eigen::Quaterniond> q = NormalizedUnitQuaternion(1 + 5e-7, 0, 0, 0, "q_is");
  ASSERT_THAT(q, IsOk());
  EXPECT_THAT(*q, IsRotation());
  EXPECT_THAT(NormalizedUnitQuaternion(0.9, 0, 0, 0, "IhdstSample[17].q"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("IhdstSample[17].q norm = 0.9; must be within 1e-06 of 1")));
  EXPECT_THAT(NormalizedUnitQuaternion(0, 0, 0, 0, "q"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("norm = 0")));
  EXPECT_THAT(NormalizedUnitQuaternion(1, NAN, 0, 0, "q"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("q.x = nan")));
  EXPECT_THAT(NormalizedUnitQuaternion(1, 0, 0, INFINITY, "q"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("q.z = inf")));
}

TEST(AngleBetween, IsTheGeodesicAngleAndIgnoresSigns) {
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Quaterniond b = a * Eigen::Quaterniond(Eigen::AngleAxisd(0.25, Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(AngleBetween(a, b), 0.25, kAngleRoundingRad);
  EXPECT_NEAR(AngleBetween(Flip(a), b), 0.25, kAngleRoundingRad);
  EXPECT_EQ(AngleBetween(a, Flip(a)), 0.0);
  // Tiny and maximal angles keep full accuracy.
  const Eigen::Quaterniond tiny = a * ExpSo3(Eigen::Vector3d(1e-12, 0, 0));
  // Absolute accuracy is that of the quaternion product, ~1e-17 rad (2e-12 arcsec).
  EXPECT_NEAR(AngleBetween(a, tiny), 1e-12, kTinyAngleToleranceRad);
  const Eigen::Quaterniond half_turn = a * ExpSo3(Eigen::Vector3d(0, 0, kPi));
  EXPECT_NEAR(AngleBetween(a, half_turn), kPi, kAngleRoundingRad);
}

TEST(Slerp, FollowsTheShorterArcWhateverTheSigns) {
  const Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond b(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()));
  const Eigen::Quaterniond half(Eigen::AngleAxisd(kPi / 4, Eigen::Vector3d::UnitZ()));
  EXPECT_THAT(Slerp(a, b, 0.5), RotationNear(half, kAlgebraToleranceRad));
  EXPECT_THAT(Slerp(a, Flip(b), 0.5), RotationNear(half, kAlgebraToleranceRad));
  EXPECT_THAT(Slerp(Flip(a), b, 0.5), RotationNear(half, kAlgebraToleranceRad));
  EXPECT_THAT(Slerp(a, b, 0.0), RotationNear(a, kAlgebraToleranceRad));
  EXPECT_THAT(Slerp(a, b, 1.0), RotationNear(b, kAlgebraToleranceRad));
  // Between two nearly equal attitudes (1 µas apart) the result is exact too.
  const Eigen::Quaterniond c = b * ExpSo3(Eigen::Vector3d(0, 4.8e-12, 0));
  EXPECT_NEAR(AngleBetween(Slerp(b, c, 0.5), b), 2.4e-12, kNearlyEqualSlerpToleranceRad);
}

TEST(WrapPi, MapsIntoTheHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(WrapPi(kPi), kPi);
  EXPECT_DOUBLE_EQ(WrapPi(-kPi), kPi);
  EXPECT_DOUBLE_EQ(WrapPi(3 * kPi), kPi);
  EXPECT_NEAR(WrapPi(2 * kPi + 0.1), 0.1, kAngleRoundingRad);
  EXPECT_NEAR(WrapPi(-kPi - 0.1), kPi - 0.1, kAngleRoundingRad);
  EXPECT_TRUE(std::isnan(WrapPi(std::nan(""))));
  EXPECT_TRUE(std::isnan(WrapPi(INFINITY)));
}

// The shortcut for angles one turn off must be bit for bit the remainder it replaces, at the
// edges (±π, ±3π and their neighbours) and far out.
TEST(WrapPi, IsTheIeeeRemainderBitForBit) {
  const auto reference = [](double x) {
    double r = std::remainder(x, 2.0 * kPi);
    if (r <= -kPi) r += 2.0 * kPi;
    return r;
  };
  std::vector<double> angles;
  for (double edge : {kPi, 3 * kPi, 4 * kPi, 5 * kPi, 2 * kPi, 0.0}) {
    for (double sign : {1.0, -1.0}) {
      double x = sign * edge;
      for (int k = 0; k < 4; ++k) x = std::nextafter(x, -INFINITY);
      for (int k = 0; k < 9; ++k, x = std::nextafter(x, INFINITY)) angles.push_back(x);
    }
  }
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> near(-5 * kPi, 5 * kPi), far(-1e6, 1e6);
  for (int i = 0; i < 200000; ++i) angles.push_back(i % 2 ? near(rng) : far(rng));
  for (double x : angles) {
    const double got = WrapPi(x);
    ASSERT_EQ(got, reference(x)) << "x = " << x;
    ASSERT_GT(got, -kPi) << "x = " << x;
    ASSERT_LE(got, kPi) << "x = " << x;
  }
}

TEST(Euler, QuaternionFromEulerIsRzRyRx) {
  for (double roll : {-3.0, -0.4, 0.0, 1.2, kPi}) {
    for (double pitch : {-kPi / 2, -1.0, 0.0, 0.7, kPi / 2}) {
      for (double yaw : {-kPi + 1e-9, -2.0, 0.0, 0.3, kPi}) {
        const Eigen::Quaterniond expected(ZyxClosedForm(roll, pitch, yaw));
        EXPECT_THAT(QuaternionFromEuler({roll, pitch, yaw}), RotationNear(expected, 1e-15));
      }
    }
  }
}

TEST(Euler, RoundTripsAwayFromGimbalLockReturnTheSameAngles) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> any(-kPi, kPi);
  std::uniform_real_distribution<double> pitch(-kPi / 2 + 1e-3, kPi / 2 - 1e-3);
  for (int i = 0; i < 2000; ++i) {
    const EulerZyx e{any(rng), pitch(rng), any(rng)};
    for (const Eigen::Quaterniond& q : {QuaternionFromEuler(e), Flip(QuaternionFromEuler(e))}) {
      const EulerZyx back = EulerFromQuaternion(q);
      EXPECT_NEAR(WrapPi(back.roll - e.roll), 0, kEulerRoundTripToleranceRad);
      EXPECT_NEAR(back.pitch - e.pitch, 0, kEulerRoundTripToleranceRad);
      EXPECT_NEAR(WrapPi(back.yaw - e.yaw), 0, kEulerRoundTripToleranceRad);
    }
  }
}

TEST(Euler, YawAndRollAtPlusMinus180StayInRange) {
  const EulerZyx e = EulerFromQuaternion(QuaternionFromEuler({kPi, 0.2, kPi}));
  EXPECT_DOUBLE_EQ(e.roll, kPi);  // (−180°, 180°]: +180°, never −180°
  EXPECT_DOUBLE_EQ(e.yaw, kPi);
  EXPECT_NEAR(e.pitch, 0.2, kAngleRoundingRad);
  const EulerZyx f = EulerFromQuaternion(QuaternionFromEuler({0, 0, -kPi + 1e-12}));
  EXPECT_NEAR(f.yaw, -kPi + 1e-12, kAngleRoundingRad);
}

TEST(Euler, NearAndAtPitchNinetyTheRotationIsReproduced) {
  // Close to ±90° the individual angles are ill-defined but the rotation must round-trip.
  for (double sign : {1.0, -1.0}) {
    for (double offset : {0.0, 1e-15, 1e-12, 1e-9 * kDegToRad, 1e-6, 1e-3}) {
      for (double roll : {0.0, 0.5, -2.5}) {
        for (double yaw : {0.0, 1.0, kPi, -3.0}) {
          const EulerZyx e{roll, sign * (kPi / 2 - offset), yaw};
          const Eigen::Quaterniond q = QuaternionFromEuler(e);
          const EulerZyx back = EulerFromQuaternion(q);
          SCOPED_TRACE(absl::StrFormat("pitch %.17g roll %g yaw %g", e.pitch, roll, yaw));
          EXPECT_THAT(QuaternionFromEuler(back), RotationNear(q, 1e-14));
          EXPECT_LE(std::abs(back.pitch), kPi / 2);
        }
      }
    }
  }
  // Exactly at lock: roll = 0 and yaw carries yaw − roll (+90°) or yaw + roll (−90°).
  const EulerZyx up = EulerFromQuaternion(QuaternionFromEuler({0.5, kPi / 2, 1.0}));
  EXPECT_EQ(up.roll, 0.0);
  EXPECT_NEAR(up.yaw, 0.5, kEulerRoundTripToleranceRad);
  EXPECT_DOUBLE_EQ(up.pitch, kPi / 2);
  const EulerZyx down = EulerFromQuaternion(QuaternionFromEuler({0.5, -kPi / 2, 1.0}));
  EXPECT_EQ(down.roll, 0.0);
  EXPECT_NEAR(down.yaw, 1.5, kEulerRoundTripToleranceRad);
  EXPECT_DOUBLE_EQ(down.pitch, -kPi / 2);
}

TEST(So3, ExpMatchesAngleAxisAndLogInvertsIt) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.81).normalized();
  for (double angle : {0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1e-3, 1.0, 3.0, kPi - 1e-8, kPi}) {
    SCOPED_TRACE(absl::StrFormat("angle %.17g", angle));
    const Eigen::Quaterniond q = ExpSo3(angle * axis);
    EXPECT_THAT(q, IsRotation());
    EXPECT_THAT(q, RotationNear(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)), 1e-15));
    const Eigen::Vector3d back = LogSo3(q);
    // Relative accuracy for small angles; absolute 1e-15 rad elsewhere.
    EXPECT_NEAR((back - angle * axis).norm(), 0, std::max(kAngleRoundingRad, angle * kLogRoundingRelative));
    EXPECT_NEAR(LogSo3(Flip(q)).norm(), angle, std::max(kAngleRoundingRad, angle * kLogRoundingRelative));
  }
  EXPECT_EQ(LogSo3(Eigen::Quaterniond::Identity()).norm(), 0.0);
  // At exactly π the two rotation vectors ±π·axis are the same rotation.
  const Eigen::Vector3d at_pi = LogSo3(ExpSo3(kPi * axis));
  EXPECT_NEAR(at_pi.norm(), kPi, kAngleRoundingRad);
  EXPECT_NEAR(std::abs(at_pi.normalized().dot(axis)), 1.0, kAxisCosineTolerance);
}

TEST(So3, LogOfRandomRotationsRoundTrips) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
    EXPECT_THAT(ExpSo3(LogSo3(q)), RotationNear(q, kAlgebraToleranceRad));
    EXPECT_LE(LogSo3(q).norm(), kPi + 1e-15);
  }
}

TEST(Canonical, HasNonNegativeScalar) {
  const Eigen::Quaterniond q(-0.5, 0.5, -0.5, 0.5);
  EXPECT_GE(Canonical(q).w(), 0);
  EXPECT_THAT(Canonical(q), RotationNear(q, 0.0));
}

}  // namespace
}  // namespace starref
