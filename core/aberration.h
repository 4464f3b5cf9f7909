// aberration.h — optional correction of an IHDST attitude for stellar aberration.
//
// A tracker that matches the stars it sees (apparent directions, displaced towards the observer's
// velocity by up to |v|/c ≈ 20.5″ for the Earth's orbit) against catalogue (natural) directions,
// without correcting for aberration, reports an attitude whose boresight is off by the
// aberration of the boresight direction: cross-boresight only, up to about 21″ in all (annual
// 20.5″, diurnal ≤ 0.32″ at the equator, a 250 m/s aircraft 0.17″). The correction here is the
// rotation that takes the reported boresight b̂ to its aberrated direction ab(b̂) (ERFA eraAb,
// relativistic, with the Sun's deflection-free term), applied in the inertial frame:
//
//   q_is(true) = q_R ⊗ q_is(reported),   R b̂ = ab(b̂)
//
// What no rotation can absorb: across the field of view aberration also changes the scale,
// radially by (v·b̂)/c × the off-axis angle — at most 20.5″ × 0.087 ≈ 1.8″ at the edge of a 10°
// field — and, to second order, by (v/c)² ≈ 2 mas. A tracker's own plate-scale calibration takes
// most of the first; neither is a rotation, so neither is corrected here.
#ifndef STARREF_CORE_ABERRATION_H_
#define STARREF_CORE_ABERRATION_H_

#include "Eigen/Geometry"
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/time.h"
#include "core/warnings.h"

namespace starref {

// Which parts of the observer's velocity to correct for; all off by default.
struct AberrationTerms {
  bool annual = false;   // the Earth's barycentric velocity (ERFA eraEpv00)
  bool diurnal = false;  // the Earth's rotation at the observer's position
  bool vehicle = false;  // the vehicle's own velocity over the ground
  bool any() const { return annual || diurnal || vehicle; }
};

// "annual,diurnal,vehicle" (any subset, comma separated), "all" or "none".
absl::StatusOr<AberrationTerms> ParseAberrationTerms(absl::string_view text);
// The text ParseAberrationTerms reads back: "none", or the terms ("annual,diurnal").
std::string FormatAberrationTerms(const AberrationTerms& terms);

// The observer's motion relative to the solar-system barycentre.
struct ObserverMotion {
  Eigen::Vector3d velocity_gcrs_mps = Eigen::Vector3d::Zero();  // GCRS axes
  double sun_distance_au = 1.0;                                 // for eraAb
};

// The Earth's barycentric velocity and Sun distance at t (annual term), or zero velocity.
// eraEpv00 is valid 1900–2100; outside, a warning.
ObserverMotion EarthMotion(TaiTime t, bool annual, Warnings* warnings);

// Adds to `motion` the Earth-rotation velocity at `ecef_m` (diurnal) and the vehicle velocity
// given in Earth-fixed axes, both rotated into GCRS with q_ei (R(q_ei) = C_i^e).
void AddEarthFixedVelocity(const Eigen::Vector3d& velocity_ecef_mps, const Eigen::Quaterniond& q_ei,
                           ObserverMotion* motion);

// The Earth-rotation velocity of a point fixed to the Earth at `ecef_m`, Earth-fixed axes.
Eigen::Vector3d DiurnalVelocityEcef(const Eigen::Vector3d& ecef_m);

// The true q_is of a tracker that reported `q_is_reported` without correcting aberration.
Eigen::Quaterniond CorrectStellarAberration(const Eigen::Quaterniond& q_is_reported, const ObserverMotion& motion);

}  // namespace starref

#endif  // STARREF_CORE_ABERRATION_H_
