// Tests of core/samples: the quaternion norm tolerance by printed decimals, the components passed
// on to a receiver with the API's tolerance, and the longitude range's open end.
#include "core/samples.h"

#include <cmath>
#include <random>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

TEST(QuaternionNormTolerance, IsFourUnitsOfTheLastDecimalBetweenOneMillionthAndFourTenThousandths) {
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(0), 4e-4);
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(3), 4e-4);  // 4e-3 capped
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(4), 4e-4);
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(5), 4e-5);
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(6), 4e-6);
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(7), 1e-6);  // 4e-7 raised to the API's 1e-6
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(17), 1e-6);
  EXPECT_DOUBLE_EQ(QuaternionNormTolerance(-2), 4e-4);  // "1e2"
}

// Rounding each component to d places moves the norm by at most 4 · ½·10^-d: every random unit
// quaternion printed with 4 to 8 decimals is accepted under the rule, and normalised.
TEST(IhdstSampleFromValues, AcceptsEveryUnitQuaternionPrintedWithFourOrMoreDecimals) {
  std::mt19937_64 rng(20261218);
  std::normal_distribution<double> gauss;
  for (int decimals = 4; decimals <= 8; ++decimals) {
    double worst_deviation = 0;
    for (int n = 0; n < 2000; ++n) {
      Eigen::Vector4d v(gauss(rng), gauss(rng), gauss(rng), gauss(rng));
      v.normalize();
      std::array<double, 4> printed;
      for (int k = 0; k < 4; ++k) printed[k] = std::stod(absl::StrFormat("%.*f", decimals, v[k]));
      const double norm = std::sqrt(printed[0] * printed[0] + printed[1] * printed[1] + printed[2] * printed[2] +
                                    printed[3] * printed[3]);
      worst_deviation = std::max(worst_deviation, std::abs(norm - 1));
      absl::StatusOr<IhdstSample> s =
          IhdstSampleFromValues(TaiTime{0}, printed, true, QuaternionNormTolerance(decimals));
      ASSERT_THAT(s, IsOk()) << decimals << " decimals, norm " << norm;
      constexpr double kNormalisedTolerance = 1e-15;
      EXPECT_NEAR(s->q_is.norm(), 1, kNormalisedTolerance);
    }
    // The rule is not vacuous: with 4 or 5 decimals the printed norms do leave the API's 1e-6.
    if (decimals <= 5) {
      EXPECT_GT(worst_deviation, kUnitNormTolerance) << decimals;
    }
  }
  // A corrupted sample is still refused: 0.9999 with five decimals is 1e-4 off, past 4e-5.
  EXPECT_THAT(IhdstSampleFromValues(TaiTime{0}, {0.99990, 0.00000, 0.00000, 0.00000}, true, QuaternionNormTolerance(5)),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("q_is norm = 0.9999; must be within 4e-05 of 1")));
}

TEST(ComponentsForUnitNormCheck, PassesNumbersThatMeetTheApiToleranceAsGivenAndNormalisesTheRest) {
  const std::array<double, 4> exact{0.5, -0.5, 0.5, -0.5};
  EXPECT_EQ(ComponentsForUnitNormCheck(exact, Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5)), exact);
  const std::array<double, 4> near{1 + 5e-7, 0, 0, 0};  // within 1e-6: sent as printed
  EXPECT_EQ(ComponentsForUnitNormCheck(near, Eigen::Quaterniond(1, 0, 0, 0)), near);
  const std::array<double, 4> five_decimals{0.70711, 0, 0, 0.70711};
  const Eigen::Quaterniond normalised = Eigen::Quaterniond(0.70711, 0, 0, 0.70711).normalized();
  const std::array<double, 4> sent = ComponentsForUnitNormCheck(five_decimals, normalised);
  EXPECT_EQ(sent[0], normalised.w());
  EXPECT_EQ(sent[3], normalised.z());
}

TEST(PositionFromDegrees, TakesLongitudeFromMinus180UpToButNot360) {
  EXPECT_THAT(PositionFromDegrees(0, -180, 0), IsOk());
  EXPECT_THAT(PositionFromDegrees(0, 200, 0), IsOk());  // eastward longitude, 160° W
  EXPECT_THAT(PositionFromDegrees(0, 359.999999, 0), IsOk());
  SampleValue bad = SampleValue::kNone;
  EXPECT_THAT(PositionFromDegrees(0, 360, 0, &bad),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("lon_deg = 360; must be within [-180, 360)")));
  EXPECT_EQ(bad, SampleValue::kLongitude);
  EXPECT_THAT(PositionFromDegrees(0, -180.5, 0),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("lon_deg = -180.5")));
}

}  // namespace
}  // namespace starref
