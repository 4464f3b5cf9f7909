// matchers.h — gmock matchers for statuses and rotations, and the tolerances the tests share.
#ifndef STARREF_TESTS_MATCHERS_H_
#define STARREF_TESTS_MATCHERS_H_

#include <string>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/units.h"
#include "gmock/gmock.h"

namespace starref::testing {

// Named tolerances, each with its reason.
// The reference vectors state that a faithful model reproduces them "to well under 0.01 mas";
// the issue asks for 0.01 mas in every row.
inline constexpr double kReferenceToleranceMas = 0.01;
// Grid interpolation against ERFA's direct chain: design §4 allows 1 µas.
inline constexpr double kInterpolationToleranceMicroarcsec = 1.0;
// Pure double-precision algebra on unit quaternions (a few dozen operations): ~1e-15 rad.
inline constexpr double kAlgebraToleranceRad = 1e-13;

inline const absl::Status& GetStatus(const absl::Status& s) { return s; }
template <typename T>
const absl::Status& GetStatus(const absl::StatusOr<T>& s) {
  return s.status();
}

MATCHER(IsOk, "is OK") {
  const absl::Status& s = GetStatus(arg);
  if (!s.ok()) *result_listener << "status is " << s;
  return s.ok();
}

// StatusIs(code, message_matcher): the code and a matcher on the message.
MATCHER_P2(StatusIs, code, message_matcher, absl::StrFormat("has code %s", absl::StatusCodeToString(code))) {
  const absl::Status& s = GetStatus(arg);
  *result_listener << "status is " << s;
  return s.code() == code && ::testing::ExplainMatchResult(message_matcher, std::string(s.message()), result_listener);
}

// The rotation of `arg` (a quaternion) is within `tol_rad` (geodesic angle) of `expected`,
// whatever the signs of the two.
MATCHER_P2(RotationNear, expected, tol_rad,
           absl::StrFormat("is within %.3g arcsec of the expected rotation", tol_rad* kRadToArcsec)) {
  const double angle = AngleBetween(arg, expected);
  *result_listener << absl::StrFormat(
      "angle = %.6g arcsec; got [%.17g, %.17g, %.17g, %.17g] want [%.17g, %.17g, %.17g, %.17g]", angle * kRadToArcsec,
      arg.w(), arg.x(), arg.y(), arg.z(), expected.w(), expected.x(), expected.y(), expected.z());
  return angle <= tol_rad;
}

MATCHER(IsRotation, "is a unit quaternion") {
  *result_listener << "norm - 1 = " << arg.norm() - 1.0;
  return std::abs(arg.norm() - 1.0) < 1e-12;
}

}  // namespace starref::testing

#endif  // STARREF_TESTS_MATCHERS_H_
