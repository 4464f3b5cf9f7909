// clock_drift.h — an INS clock that runs fast or slow: τ(t) = τ₀ + κ·(t − t_mid) (design §6.1).
//
// With X and Y held at an estimate, the time offset of each of 20 equal windows of the flight is
// one Gauss–Newton step in τ alone (the residual's derivative in τ by central differences of
// 1 ms), with its variance from the window's information under the declared noise scaled by the
// window's own χ²/dof when that is above 1 (the INS's slow error is not white). κ and τ at t_mid
// are the weighted straight line through the windows' offsets; σ_κ is that line's, scaled the same
// way by its own χ²/dof when above 1. The assessment pairs again along the line and repeats until
// κ moves by less than 0.01 ppm (flight_assessment.h).
#ifndef STARREF_CORE_CLOCK_DRIFT_H_
#define STARREF_CORE_CLOCK_DRIFT_H_

#include <cstdint>
#include <optional>
#include <vector>

#include "core/estimation.h"

namespace starref {

struct ClockDriftFit {
  double drift = 0, drift_sigma = 0;            // κ and its σ, s/s
  double offset_at_reference_s = 0;             // τ at the reference instant less the pairing's τ0
  int windows = 0;
};

// From the epochs (outliers flagged) at `estimate`, paired at τ0 + κ0·(t − reference): the
// correction to κ0 (drift) and to τ0 (offset_at_reference_s, relative to the pairing), or nullopt
// with fewer than 4 windows of 20 epochs.
std::optional<ClockDriftFit> FitClockDrift(const EpochLog& epochs, const std::vector<bool>& outliers,
                                           const Estimate& estimate, double dtau, const NoiseModel& noise,
                                           int64_t reference_ns);

}  // namespace starref

#endif  // STARREF_CORE_CLOCK_DRIFT_H_
