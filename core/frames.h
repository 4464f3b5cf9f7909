// frames.h — the inertial → navigation frame chain (design §1, §4):
//
//   q_ns(t) = q_ne(φ, λ) ⊗ q_ei(t) ⊗ q_is(t)
//
// i: GCRS axes; e: ITRS (IAU2006 model) or the pseudo-Earth-fixed frame of the paper (no polar
// motion); n: geodetic North-East-Down on WGS84; s: star tracker body.
//
// ReferenceConverter evaluates bias-precession-nutation (and, for the paper's model, the slow part
// of sidereal time) on a grid of nodes 1 h apart, interpolated with 4-point Lagrange polynomials,
// and the Earth rotation angle and polar motion exactly for every sample. The interpolation error
// is below 0.01 µas (tests/frames_test.cc, bench/conversion_bench.cc).
#ifndef STARREF_CORE_FRAMES_H_
#define STARREF_CORE_FRAMES_H_

#include <array>
#include <cstdint>
#include "absl/strings/string_view.h"

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "core/aberration.h"
#include "core/eop.h"
#include "core/time.h"

namespace starref {

enum class FrameModel {
  kPaper,    // IAU 2000 precession + IAU 2000B nutation + frame bias, GAST (2000B), no polar motion
  kIau2006,  // IAU 2006/2000A CIO-based chain, ERA from UT1, polar motion (eraC2t06a)
};

absl::StatusOr<FrameModel> ParseFrameModel(absl::string_view name);  // "paper" | "iau2006"
absl::string_view FrameModelName(FrameModel model);                  // lower case

// A geodetic WGS84 position; radians and metres.
struct GeodeticPosition {
  double lat_rad = 0;
  double lon_rad = 0;
  double alt_m = 0;
};

// Accepted ranges of a geodetic position (degrees, metres): longitude in [-180, 360), so that
// both the signed and the eastward convention are read, each angle once.
inline constexpr double kMinLongitudeDeg = -180;
inline constexpr double kMaxLongitudeDeg = 360;
inline constexpr double kMinAltitudeM = -11000;
inline constexpr double kMaxAltitudeM = 100000;

// PositionFromDegrees (core/samples.h) with `field` prefixing its messages ("InsSample[3].lat_deg").
absl::StatusOr<GeodeticPosition> GeodeticFromDegrees(double lat_deg, double lon_deg, double alt_m,
                                                     absl::string_view field);

// q_ne: attitude of the Earth frame relative to local NED, R(q_ne) = C_e^n. Built from
// GeographicLib's local ENU basis (a permutation of NED). Height does not enter.
Eigen::Quaterniond Qne(const GeodeticPosition& position);

// The Earth-fixed position of `position` in metres (ITRS/WGS84), from GeographicLib.
Eigen::Vector3d EcefPosition(const GeodeticPosition& position);

// q_(GCRS, J2000): the attitude of the J2000 mean equator and equinox (EME2000) relative to GCRS
// axes, C_J2000^GCRS = rbᵀ with rb the IAU 2006 frame bias of eraBp06 (about 23 mas; constant).
Eigen::Quaterniond QGcrsJ2000();

// q_ei by ERFA directly for every call (eraC2t06a, or eraPnm00b with eraGst00b): the reference
// path the interpolated one is measured against. About 40 µs a call.
Eigen::Quaterniond QeiDirect(FrameModel model, TaiTime t, const EarthOrientation& eo);

// Converts inertial attitudes to the navigation frame. Keeps a small cache of grid nodes, so it
// is not thread-safe: use one per thread or session. Samples may come in any time order.
class ReferenceConverter {
 public:
  static constexpr double kDefaultGridStepS = 3600.0;

  // `aberration` selects the optional stellar-aberration correction of q_is in Qns (off).
  explicit ReferenceConverter(FrameModel model, AberrationTerms aberration = {},
                              double grid_step_s = kDefaultGridStepS);

  FrameModel model() const { return model_; }
  const AberrationTerms& aberration() const { return aberration_; }

  // q_ei: attitude of the inertial frame relative to the Earth frame, R(q_ei) = C_i^e.
  // The paper's model ignores eo.xp_rad and eo.yp_rad.
  Eigen::Quaterniond Qei(TaiTime t, const EarthOrientation& eo);

  // q_ni = q_ne ⊗ q_ei: attitude of the inertial frame relative to local NED, R = C_i^n.
  Eigen::Quaterniond Qni(TaiTime t, const GeodeticPosition& position, const EarthOrientation& eo);

  // q_ns = q_ni ⊗ q_is: the star tracker's attitude relative to local NED. With aberration
  // terms selected, q_is is first corrected (core/aberration.h); `velocity_ned_mps` is the
  // vehicle's velocity over the ground (north, east, down), used by the vehicle term only.
  // The size of the correction, radians, goes to `*aberration_rad` when that is not null.
  Eigen::Quaterniond Qns(TaiTime t, const GeodeticPosition& position, const EarthOrientation& eo,
                         const Eigen::Quaterniond& q_is,
                         const Eigen::Vector3d& velocity_ned_mps = Eigen::Vector3d::Zero(),
                         double* aberration_rad = nullptr, Warnings* warnings = nullptr);

 private:
  // One grid node at epoch τ = J2000 + index · step: the quaternion of the slowly varying celestial
  // part at TT = τ (GCRS→CIRS for IAU2006, GCRS→true-of-date for the paper) and, for the paper,
  // GAST − ERA at UT1 = τ (eraGst00b takes UT1 as its only time argument).
  struct Node {
    int64_t index = INT64_MIN;
    std::array<double, 4> q{};  // w, x, y, z
    double gast_minus_era = 0;
  };
  static constexpr int kCacheSlots = 16;

  const Node& NodeAt(int64_t index);
  // 4-point Lagrange interpolation of the node quaternions at TT, and of GAST − ERA at UT1.
  Eigen::Quaterniond CelestialAt(const JulianDate& tt);
  double GastMinusEraAt(const JulianDate& ut1);
  // The first of the four nodes around `jd` and the Lagrange weights.
  int64_t Stencil(const JulianDate& jd, std::array<double, 4>* weights) const;

  FrameModel model_;
  AberrationTerms aberration_;
  double grid_step_days_;
  std::array<Node, kCacheSlots> cache_;
};

}  // namespace starref

#endif  // STARREF_CORE_FRAMES_H_
