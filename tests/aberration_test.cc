// Tests of the optional stellar-aberration correction against the classical first-order formula
// δ = |b × v| / c (independent of eraAb) and known velocities.
#include "core/aberration.h"

#include <random>

#include "core/frames.h"
#include "core/rotation.h"
#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

constexpr double kC = 299792458.0;
// First-order aberration leaves out (v/c)² ≈ 1e-8 rad ≈ 2 mas.
constexpr double kFirstOrderToleranceArcsec = 0.005;
// eraAb adds the Sun-potential and second-order terms to |b × v|/c: 3e-7 of the whole for 250 m/s.
constexpr double kFirstOrderRelative = 1e-6;
// The Earth–Sun distance on 20 August (1.0117 au) to 3 decimals; 0.004 au is some 20 days of change
// then, against the 0.983–1.017 au of the year: it catches a wrong date, not ERFA's ephemeris.
constexpr double kSunDistanceToleranceAu = 0.004;
// ω·a = 465.101 m/s, quoted to 0.01 m/s.
constexpr double kDiurnalSpeedToleranceMps = 0.01;
// cos(90°) in double leaves the pole 4e-10 m off the axis, a speed of 3e-14 m/s: rounding only.
constexpr double kPoleSpeedToleranceMps = 1e-9;
// A component of a unit vector after a handful of double operations: rounding only.
constexpr double kUnitVectorComponentTolerance = 1e-12;
// The correction's rotation vector (~1e-4 rad) is read off a product of unit quaternions whose
// components round at ~1e-16: a few ulp.
constexpr double kPerpendicularToleranceRad = 1e-15;
// The reported size is the angle of the correction applied; composing it with the frame chain
// rounds at ~1e-16 rad a product.
constexpr double kAppliedSizeToleranceRad = 1e-14;

const TaiTime kFlightTime{(58715 - kMjdTaiEpoch) * kNanosPerDay + 72037 * kNanosPerSecond};

TEST(EarthMotion, HasTheOrbitalSpeedAndSunDistance) {
  // Earth's orbital speed is 29.29–30.29 km/s (perihelion/aphelion); in August ~29.5 km/s.
  const ObserverMotion m = EarthMotion(kFlightTime, true, nullptr);
  EXPECT_GT(m.velocity_gcrs_mps.norm(), 29.2e3);
  EXPECT_LT(m.velocity_gcrs_mps.norm(), 30.3e3);
  EXPECT_NEAR(m.sun_distance_au, 1.012, kSunDistanceToleranceAu);  // 20 August
  EXPECT_EQ(EarthMotion(kFlightTime, false, nullptr).velocity_gcrs_mps.norm(), 0.0);
}

TEST(DiurnalVelocity, Is465MetresPerSecondAtTheEquatorAndZeroAtThePoles) {
  const Eigen::Vector3d equator = EcefPosition(*GeodeticFromDegrees(0, 0, 0, "p"));
  EXPECT_NEAR(DiurnalVelocityEcef(equator).norm(), 465.10, kDiurnalSpeedToleranceMps);
  EXPECT_NEAR(DiurnalVelocityEcef(equator).normalized().y(), 1.0, kUnitVectorComponentTolerance);  // eastwards
  EXPECT_NEAR(DiurnalVelocityEcef(EcefPosition(*GeodeticFromDegrees(90, 0, 0, "p"))).norm(), 0, kPoleSpeedToleranceMps);
}

TEST(CorrectStellarAberration, MatchesTheFirstOrderFormulaAndNeverRotatesAboutTheBoresight) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  const ObserverMotion motion = EarthMotion(kFlightTime, true, nullptr);
  double largest = 0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Quaterniond q_is = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
    const Eigen::Quaterniond corrected = CorrectStellarAberration(q_is, motion);
    const Eigen::Vector3d b = q_is * Eigen::Vector3d::UnitZ();
    const double expected = b.cross(motion.velocity_gcrs_mps).norm() / kC;
    const double angle = AngleBetween(corrected, q_is);
    EXPECT_NEAR(angle * kRadToArcsec, expected * kRadToArcsec, kFirstOrderToleranceArcsec);
    // The correction is a rotation about an axis perpendicular to the boresight, moving it
    // towards the velocity.
    const Eigen::Vector3d axis = LogSo3(corrected * q_is.conjugate());
    EXPECT_NEAR(axis.dot(b), 0, kPerpendicularToleranceRad);
    const Eigen::Vector3d moved = corrected * Eigen::Vector3d::UnitZ();
    EXPECT_GE((moved - b).dot(motion.velocity_gcrs_mps), 0);
    largest = std::max(largest, angle * kRadToArcsec);
  }
  EXPECT_LT(largest, 21.0);
  EXPECT_GT(largest, 19.0);  // 500 random boresights come close to the 20.3″ maximum
}

TEST(CorrectStellarAberration, IsTheIdentityWithNoVelocityAndIgnoresTheSignOfQ) {
  const Eigen::Quaterniond q_is = Eigen::Quaterniond(0.2, 0.4, -0.1, 0.9).normalized();
  EXPECT_THAT(CorrectStellarAberration(q_is, ObserverMotion{}), RotationNear(q_is, 0.0));
  const ObserverMotion motion = EarthMotion(kFlightTime, true, nullptr);
  const Eigen::Quaterniond flipped(-q_is.w(), -q_is.x(), -q_is.y(), -q_is.z());
  EXPECT_THAT(CorrectStellarAberration(flipped, motion), RotationNear(CorrectStellarAberration(q_is, motion), 1e-15));
}

TEST(ReferenceConverter, AppliesOnlyTheSelectedAberrationTerms) {
  const GeodeticPosition p = *GeodeticFromDegrees(0, 10, 0, "p");
  const EarthOrientation eo{-37.1, 0, 0};
  const Eigen::Quaterniond q_is = Eigen::Quaterniond(0.2, 0.4, -0.1, 0.9).normalized();
  ReferenceConverter off(FrameModel::kIau2006);
  ReferenceConverter diurnal(FrameModel::kIau2006, {.diurnal = true});
  ReferenceConverter vehicle(FrameModel::kIau2006, {.vehicle = true});
  double size = -1;
  const Eigen::Quaterniond plain = off.Qns(kFlightTime, p, eo, q_is, {250, 0, 0}, &size);
  EXPECT_EQ(size, 0.0);
  diurnal.Qns(kFlightTime, p, eo, q_is, {}, &size);
  EXPECT_GT(size * kRadToArcsec, 0);
  EXPECT_LE(size * kRadToArcsec, 465.1 / kC * kRadToArcsec + 1e-6);  // ≤ 0.32″
  // 250 m/s northwards: at most 0.172″, and exactly |b × v|/c to first order.
  const Eigen::Quaterniond moved = vehicle.Qns(kFlightTime, p, eo, q_is, {250, 0, 0}, &size);
  const Eigen::Vector3d v_i = (Qne(p) * off.Qei(kFlightTime, eo)).conjugate() * Eigen::Vector3d(250, 0, 0);
  const Eigen::Vector3d b = q_is * Eigen::Vector3d::UnitZ();
  // eraAb adds the Sun-potential and second-order terms: 3e-7 of the whole here.
  EXPECT_NEAR(size, b.cross(v_i).norm() / kC, kFirstOrderRelative * size);
  EXPECT_NEAR(AngleBetween(moved, plain), size, kAppliedSizeToleranceRad);
}

TEST(ParseAberrationTerms, ReadsListsAndRefusesUnknownTerms) {
  const AberrationTerms t = *ParseAberrationTerms("annual,vehicle");
  EXPECT_TRUE(t.annual);
  EXPECT_FALSE(t.diurnal);
  EXPECT_TRUE(t.vehicle);
  EXPECT_FALSE(ParseAberrationTerms("none")->any());
  EXPECT_TRUE(ParseAberrationTerms("all")->diurnal);
  EXPECT_THAT(ParseAberrationTerms("annual,gravitational"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("\"annual,gravitational\"")));
}

}  // namespace
}  // namespace starref
