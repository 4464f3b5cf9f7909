#include "core/rotation.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/units.h"

namespace starref {

absl::StatusOr<Eigen::Quaterniond> NormalizedUnitQuaternion(double w, double x, double y, double z,
                                                            absl::string_view field, double tolerance) {
  static constexpr const char* kComponent[] = {"w", "x", "y", "z"};
  const double c[] = {w, x, y, z};
  for (int i = 0; i < 4; ++i) {
    if (!std::isfinite(c[i])) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s.%s = %g; must be a finite number", field, kComponent[i], c[i]));
    }
  }
  const double norm = std::sqrt(w * w + x * x + y * y + z * z);
  if (!(std::abs(norm - 1.0) <= tolerance)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s norm = %.9g; must be within %g of 1", field, norm, tolerance));
  }
  return Eigen::Quaterniond(w / norm, x / norm, y / norm, z / norm);
}

Eigen::Quaterniond Canonical(const Eigen::Quaterniond& q) {
  if (q.w() < 0 || (q.w() == 0 && std::signbit(q.w()))) {
    return Eigen::Quaterniond(-q.w(), -q.x(), -q.y(), -q.z());
  }
  return q;
}

double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::Quaterniond d = a.conjugate() * b;
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
}

Eigen::Quaterniond Slerp(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double t) {
  // a ⊗ exp(t · log(a* ⊗ b)) along the shorter arc; LogSo3 takes the w ≥ 0 representative.
  const Eigen::Vector3d delta = LogSo3(a.conjugate() * b);
  return a * ExpSo3(t * delta);
}

double WrapPi(double angle_rad) {
  constexpr double kTwoPi = 2.0 * kPi;
  if (angle_rad > -kPi && angle_rad <= kPi) return angle_rad;
  // One turn off (any difference of two wrapped angles): x ∓ 2π is exact for π ≤ |x| ≤ 4π
  // (Sterbenz), so when it lands in (−π, π] it is what std::remainder gives, bit for bit, at a
  // fraction of its cost. This runs for every Euler angle of every epoch.
  const double once = angle_rad > 0 ? angle_rad - kTwoPi : angle_rad + kTwoPi;
  if (once > -kPi && once <= kPi) return once;
  double wrapped = std::remainder(angle_rad, kTwoPi);  // far off, NaN and ±∞ (NaN)
  if (wrapped <= -kPi) wrapped += kTwoPi;
  return wrapped;
}

Eigen::Quaterniond QuaternionFromEuler(const EulerZyx& euler) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(euler.yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(euler.pitch, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(euler.roll, Eigen::Vector3d::UnitX()));
}

EulerZyx EulerFromQuaternion(const Eigen::Quaterniond& q) {
  // Bernardes & Viollet (2022), "Quaternion to Euler angles conversion: a direct, general and
  // computationally efficient method", for the Tait-Bryan sequence z-y-x. The middle angle comes
  // from the ratio of two hypotenuses and the outer angles from half-angle sums and differences,
  // so no asin of a number near 1 is ever taken.
  const double a = q.w() - q.y();
  const double b = q.x() + q.z();
  const double c = q.w() + q.y();
  const double d = q.x() - q.z();
  const double h_ab = std::hypot(a, b);
  const double h_cd = std::hypot(c, d);
  EulerZyx e;
  e.pitch = 2.0 * std::atan2(h_cd, h_ab) - kPi / 2;
  constexpr double kLockRatio = 1e-14;
  if (h_ab <= kLockRatio * h_cd) {  // pitch = +90°: only yaw − roll is defined.
    e.pitch = kPi / 2;
    e.roll = 0;
    e.yaw = WrapPi(-2.0 * std::atan2(d, c));
  } else if (h_cd <= kLockRatio * h_ab) {  // pitch = −90°: only yaw + roll is defined.
    e.pitch = -kPi / 2;
    e.roll = 0;
    e.yaw = WrapPi(2.0 * std::atan2(b, a));
  } else {
    const double half_sum = std::atan2(b, a);
    const double half_diff = std::atan2(d, c);
    e.yaw = WrapPi(half_sum - half_diff);
    e.roll = WrapPi(half_sum + half_diff);
  }
  return e;
}

Eigen::Quaterniond ExpSo3(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  if (theta < 1e-6) {
    // cos(θ/2) and sin(θ/2)/θ to O(θ⁴): the next terms are below 1e-26.
    const double t2 = theta * theta;
    const double w = 1.0 - t2 / 8.0 + t2 * t2 / 384.0;
    const double k = 0.5 - t2 / 48.0;
    return Eigen::Quaterniond(w, k * omega.x(), k * omega.y(), k * omega.z());
  }
  const double k = std::sin(theta / 2) / theta;
  return Eigen::Quaterniond(std::cos(theta / 2), k * omega.x(), k * omega.y(), k * omega.z());
}

Eigen::Vector3d LogSo3(const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond c = Canonical(q);
  const double n = c.vec().norm();
  if (n == 0) return Eigen::Vector3d::Zero();
  // atan2(n, w) keeps full relative accuracy both for tiny n and for w near 0 (angle near π).
  const double angle = 2.0 * std::atan2(n, c.w());
  return (angle / n) * c.vec();
}

}  // namespace starref
