// observability_advice.h — the least-determined direction of the six error angles, named, and
// the motion that would determine it.
//
// The residual of an epoch is e ≈ −δx + C_n^g(t)·δy (δx in the INS body frame g, δy in the
// navigation frame n), so a pair (δx, δy) is invisible while δx = C_n^g(t)·δy at every epoch:
// a rotation of X and Y together about an axis the body never turns away from. The weakest
// eigenvector of the covariance of (δx, δy) is such a common rotation when the motion is poor;
// it is named by the body axis of its δx part (roll x, pitch y, yaw z), and the advice is to
// turn the body about another axis. Where several directions are undetermined (an attitude that
// hardly changes), any rotation is, and the advice is to turn about two axes.
#ifndef STARREF_CORE_OBSERVABILITY_ADVICE_H_
#define STARREF_CORE_OBSERVABILITY_ADVICE_H_

#include <string>

#include "Eigen/Core"
#include "core/estimation.h"

namespace starref {

struct WeakestDirection {
  double sigma_rad = 0;  // its σ, capped at π (unknown)
  // The unit eigenvector: (δx in g, δy in n), its sign arbitrary.
  Eigen::Matrix<double, 6, 1> direction = Eigen::Matrix<double, 6, 1>::Zero();
  std::string name;    // "the common yaw of X and Y"
  std::string advice;  // "fly a bank or a pitch manoeuvre", or that none is needed
};

// `covariance`: of (δx, δy), rad², the first 6×6 block of Estimate::covariance.
WeakestDirection DescribeWeakestDirection(const Eigen::Matrix<double, 6, 6>& covariance, Observability observability);

}  // namespace starref

#endif  // STARREF_CORE_OBSERVABILITY_ADVICE_H_
