#include "core/noise_model.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/units.h"

namespace starref {

NoiseModel NoiseModel::Default() {
  return {1.0 * kArcsecToRad, 10.0 * kArcsecToRad, Eigen::Vector3d::Constant(0.01 * kDegToRad)};
}

absl::Status NoiseModel::Validate() const {
  const auto check = [](double v, const char* name) {
    if (std::isfinite(v) && v > 0) return absl::OkStatus();
    return absl::InvalidArgumentError(
        absl::StrFormat("noise model %s = %g; must be finite and greater than 0", name, v));
  };
  for (absl::Status s : {check(ihdst_cross_rad, "ihdst_cross"), check(ihdst_about_rad, "ihdst_about"),
                         check(ins_euler_rad[0], "ins_roll"), check(ins_euler_rad[1], "ins_pitch"),
                         check(ins_euler_rad[2], "ins_yaw")}) {
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

Eigen::Matrix3d NoiseModel::IhdstCovariance() const {
  return Eigen::Vector3d(ihdst_cross_rad * ihdst_cross_rad, ihdst_cross_rad * ihdst_cross_rad,
                         ihdst_about_rad * ihdst_about_rad)
      .asDiagonal();
}

Eigen::Matrix3d EulerRatesToBodyRate(double roll_rad, double pitch_rad) {
  const double sr = std::sin(roll_rad), cr = std::cos(roll_rad);
  const double sp = std::sin(pitch_rad), cp = std::cos(pitch_rad);
  Eigen::Matrix3d e;
  e << 1, 0, -sp,      //
      0, cr, sr * cp,  //
      0, -sr, cr * cp;
  return e;
}

Eigen::Matrix3d NoiseModel::InsCovariance(double roll_rad, double pitch_rad) const {
  const Eigen::Matrix3d e = EulerRatesToBodyRate(roll_rad, pitch_rad);
  return e * ins_euler_rad.cwiseAbs2().asDiagonal() * e.transpose();
}

}  // namespace starref
