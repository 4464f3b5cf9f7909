// rotation.h — unit quaternions, Z-Y-X Euler angles and the SO(3) exponential map.
//
// Conventions (design §2): Hamilton quaternions, scalar first, `Eigen::Quaterniond`. `q_ab` is the
// attitude of frame b relative to frame a; its rotation matrix is C_b^a, so v_a = C_b^a v_b, and
// q_ac = q_ab ⊗ q_bc. q and −q are the same attitude: nothing here depends on the sign of an input.
// Euler angles are Z-Y-X: C_b^n = Rz(yaw) · Ry(pitch) · Rx(roll), right-handed active rotations.
// All angles are radians.
#ifndef STARREF_CORE_ROTATION_H_
#define STARREF_CORE_ROTATION_H_

#include "absl/strings/string_view.h"

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace starref {

// How far from 1 the norm of an input quaternion may be before it is refused rather than
// normalised. 1e-6 admits quaternions printed with 7 significant digits; a norm of 0.9999 is a
// corrupted sample, not rounding.
inline constexpr double kUnitNormTolerance = 1e-6;

// Checks that [w, x, y, z] are finite with |q| within `tolerance` of 1 and returns q / |q|.
// Errors name `field`, e.g. "IhdstSample[17].q norm = 0.93; must be within 1e-06 of 1".
absl::StatusOr<Eigen::Quaterniond> NormalizedUnitQuaternion(double w, double x, double y, double z,
                                                            absl::string_view field,
                                                            double tolerance = kUnitNormTolerance);

// The same quaternion with w ≥ 0 (the representative printed in files).
Eigen::Quaterniond Canonical(const Eigen::Quaterniond& q);

// Geodesic angle between two attitudes, in [0, π] radians; insensitive to the sign of either.
double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

// Spherical linear interpolation along the shorter arc: t = 0 gives a, t = 1 gives b (up to sign).
Eigen::Quaterniond Slerp(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double t);

// Angle wrapped to (−π, π].
double WrapPi(double angle_rad);

// Z-Y-X Euler angles in radians: roll, pitch, yaw. Yaw and roll in (−π, π], pitch in [−π/2, π/2].
struct EulerZyx {
  double roll = 0;
  double pitch = 0;
  double yaw = 0;
};

// q with C = Rz(yaw) · Ry(pitch) · Rx(roll).
Eigen::Quaterniond QuaternionFromEuler(const EulerZyx& euler);

// The Z-Y-X angles of q. Computed from sums and differences of quaternion components, so that
// the result stays accurate as pitch approaches ±90°. Where pitch is within 1e-14 (relative) of
// ±90° only yaw ∓ roll is defined; the result then has roll = 0 and yaw carrying the whole angle.
EulerZyx EulerFromQuaternion(const Eigen::Quaterniond& q);

// SO(3) exponential: the unit quaternion of rotation vector `omega` (axis × angle, radians).
// Uses a Taylor series below 1e-6 rad, so it is exact to double precision at 0 and 1e-9 rad.
Eigen::Quaterniond ExpSo3(const Eigen::Vector3d& omega);

// SO(3) logarithm: the rotation vector of q with angle in [0, π]. Sign-free. Uses atan2 of the
// vector and scalar parts, well conditioned near 0 and near π; at exactly π the axis sign follows
// the vector part of q.
Eigen::Vector3d LogSo3(const Eigen::Quaterniond& q);

}  // namespace starref

#endif  // STARREF_CORE_ROTATION_H_
