// noise_model.h — the measurement noise of the two sensors (design §6).
//
// IHDST: rotation-vector noise in the star-tracker frame s, anisotropic: σ_cross about x and y,
// σ_about about the boresight z (the paper's tracker: < 1″ and < 10″, 1σ).
// INS: independent white noise on each reported Euler angle (roll, pitch, yaw), mapped to a
// rotation-vector covariance in the INS body frame g through the Euler-rate matrix at the epoch's
// attitude, so that an INS reporting Euler angles near pitch ±90° is weighted correctly.
#ifndef STARREF_CORE_NOISE_MODEL_H_
#define STARREF_CORE_NOISE_MODEL_H_

#include "Eigen/Core"
#include "absl/status/status.h"
#include "core/rotation.h"

namespace starref {

struct NoiseModel {
  double ihdst_cross_rad;         // 1σ about the tracker's x and y axes
  double ihdst_about_rad;         // 1σ about the boresight (z)
  Eigen::Vector3d ins_euler_rad;  // 1σ of roll, pitch, yaw

  // The defaults of design §9: IHDST 1″, 10″; INS 0.01° on each angle.
  static NoiseModel Default();

  // InvalidArgument unless every σ is finite and positive.
  absl::Status Validate() const;

  // Covariance of the IHDST noise in the s frame (diagonal).
  Eigen::Matrix3d IhdstCovariance() const;

  // Covariance of the INS attitude noise as a body-frame (g) rotation vector, for an INS whose
  // reported attitude has these Euler angles: E · diag(σ²) · Eᵀ with ω_g = E · (φ̇, θ̇, ψ̇).
  Eigen::Matrix3d InsCovariance(double roll_rad, double pitch_rad) const;
};

// The matrix E(roll, pitch) that maps Z-Y-X Euler-angle rates (roll, pitch, yaw) to the body
// angular velocity: ω_b = E · (φ̇, θ̇, ψ̇).
Eigen::Matrix3d EulerRatesToBodyRate(double roll_rad, double pitch_rad);

}  // namespace starref

#endif  // STARREF_CORE_NOISE_MODEL_H_
