// ins_error_model.h — the INS's slow attitude error: a navigation-frame misalignment ψ(t) that a
// strapdown INS accumulates (design §6). Per navigation axis (tilt north, tilt east, heading) it is
// a first-order Gauss–Markov process of σ and correlation time τ, and on the two tilt axes also a
// Schuler oscillation of amplitude a and period 2π √(R/g) (84.4 min). The INS's white noise on its
// Euler angles (NoiseModel::ins_euler_rad) comes on top.
//
// The text form is the one syntax of every surface (the command line, SessionConfig, HTTP,
// Python, `simulate` and flight plans):
//   auto                         estimate the model from the data (the default)
//   none                         white noise only (the paper's model)
//   gm:SIGMA_DEG/TAU_S[,schuler:AMP_DEG]   this model on every axis
#ifndef STARREF_CORE_INS_ERROR_MODEL_H_
#define STARREF_CORE_INS_ERROR_MODEL_H_

#include <string>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

// 2π √(R/g) with R = 6,371 km and g = 9.80665 m/s².
inline constexpr double kSchulerPeriodS = 5064.6;

// The plausible ranges of an INS's slow error that `auto` fits within. A fit that reaches an upper
// bound (or τ its lower bound) is not an INS error but a misread input, and is a verdict reason.
inline constexpr double kMaxGaussMarkovSigmaDeg = 0.5;
inline constexpr double kMinGaussMarkovTauS = 30;
inline constexpr double kMaxGaussMarkovTauS = 100000;
inline constexpr double kMaxSchulerAmplitudeDeg = 0.2;
// A slow error this many times the declared white level is a verdict reason too: a healthy INS's
// slow error is a few to ten times its white noise; a misread file's is hundreds.
inline constexpr double kMaxSlowToWhiteRatio = 30;

enum class InsErrorModelKind { kNone, kAuto, kFixed };

struct InsErrorModel {
  InsErrorModelKind kind = InsErrorModelKind::kAuto;
  // Per navigation axis (north, east, down): 0 σ means no Gauss–Markov process on that axis.
  Eigen::Vector3d gm_sigma_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d gm_tau_s = Eigen::Vector3d::Constant(600);
  // Per tilt axis (north, east); the heading has none.
  Eigen::Vector2d schuler_amplitude_rad = Eigen::Vector2d::Zero();

  static InsErrorModel None() { return {.kind = InsErrorModelKind::kNone}; }
  static InsErrorModel Auto() { return {.kind = InsErrorModelKind::kAuto}; }
  // gm:σ/τ[,schuler:a] on every axis.
  static InsErrorModel Fixed(double sigma_rad, double tau_s, double schuler_rad);

  bool correlated() const { return kind != InsErrorModelKind::kNone; }
  // Whether there is any slow process at all (a fitted model may have found none).
  bool HasProcess() const { return gm_sigma_rad.maxCoeff() > 0 || schuler_amplitude_rad.maxCoeff() > 0; }
};

// Parses the text form above; errors name the text, the part that is wrong and the syntax.
absl::StatusOr<InsErrorModel> ParseInsErrorModel(absl::string_view text);
// The text form: "auto", "none" or "gm:0.01/600,schuler:0.008" (a fitted model with different
// axes prints its RMS σ, mean τ and RMS amplitude).
std::string FormatInsErrorModel(const InsErrorModel& model);

}  // namespace starref

#endif  // STARREF_CORE_INS_ERROR_MODEL_H_
