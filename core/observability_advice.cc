#include "core/observability_advice.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Eigenvalues"
#include "absl/strings/str_cat.h"
#include "core/units.h"

namespace starref {
namespace {

// A direction is undetermined past the thresholds that make observability OK (estimation.h).
constexpr double kUndeterminedRatio = 20;
constexpr double kUndeterminedSigmaRad = 0.1 * kDegToRad;
// Directions with σ at least this share of the weakest's count as undetermined with it.
constexpr double kComparableShare = 0.3;
// A part of the unit eigenvector holding at least this share of it takes part in the direction.
constexpr double kShareTakingPart = 0.2;

constexpr const char* kAxisName[3] = {"roll", "pitch", "yaw"};
// What turns the body about an axis other than each.
constexpr const char* kMotionFor[3] = {
    "fly a pitch manoeuvre or a banked turn",
    "fly a banked turn or a roll manoeuvre",
    "fly a bank or a pitch manoeuvre",
};

int DominantAxis(const Eigen::Vector3d& v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return k;
}

}  // namespace

WeakestDirection DescribeWeakestDirection(const Eigen::Matrix<double, 6, 6>& covariance, Observability observability) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(covariance);
  const Eigen::Matrix<double, 6, 1> variances = eig.eigenvalues().cwiseMax(0);  // ascending
  const Eigen::Matrix<double, 6, 1> weakest = eig.eigenvectors().col(5);
  const double sigma_best = std::sqrt(std::max(variances[0], 1e-300));
  const double sigma_worst = std::sqrt(variances[5]);
  // Directions about as undetermined as the weakest: several when the attitude hardly changes
  // (a pitch-only flight has one, the others a few times better determined).
  int undetermined = 0;
  for (int k = 0; k < 6; ++k) {
    const double sigma = std::sqrt(variances[k]);
    const bool poor = sigma > kUndeterminedRatio * sigma_best || sigma > kUndeterminedSigmaRad;
    if (poor && sigma >= kComparableShare * sigma_worst) ++undetermined;
  }

  WeakestDirection out;
  out.sigma_rad = std::min(sigma_worst, kPi);
  out.direction = weakest;
  const Eigen::Vector3d x_part = weakest.head<3>(), y_part = weakest.tail<3>();
  const double x_share = x_part.squaredNorm(), y_share = y_part.squaredNorm();
  if (undetermined >= 2 && observability != Observability::kOk) {
    out.name = "the common rotation of X and Y about every axis";
    out.advice = "the attitude hardly changes: fly banked turns and pitch manoeuvres";
    return out;
  }
  if (x_share >= kShareTakingPart && y_share >= kShareTakingPart) {
    const int axis = DominantAxis(x_part);
    out.name = absl::StrCat("the common ", kAxisName[axis], " of X and Y");
    out.advice = observability == Observability::kOk ? "none: the motion determines X and Y" : kMotionFor[axis];
  } else if (x_share >= y_share) {
    out.name = absl::StrCat("the ", kAxisName[DominantAxis(x_part)], " of X (the installation)");
    out.advice = observability == Observability::kOk ? "none: the motion determines X and Y"
                                                     : "a longer flight: more epochs narrow it";
  } else {
    out.name = absl::StrCat("the ", kAxisName[DominantAxis(y_part)], " of Y (the misalignment)");
    out.advice = observability == Observability::kOk ? "none: the motion determines X and Y"
                                                     : "a longer flight: more epochs narrow it";
  }
  return out;
}

}  // namespace starref
