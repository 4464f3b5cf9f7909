// samples.h — what a valid sample is. The one validation of the values a file, a batch or a
// request carries (degrees and quaternion components as given), used by the CSV readers, the
// translation of batches, `starref convert` and ConvertReference, so that every way in accepts and
// refuses the same samples with the same words. Messages name the value without a prefix
// ("lat_deg = 91; must be within [-90, 90]"); `*bad`, when given, says which value is at fault,
// so a file reader can point at its column and a message at its field.
#ifndef STARREF_CORE_SAMPLES_H_
#define STARREF_CORE_SAMPLES_H_

#include <array>
#include <optional>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "core/align.h"
#include "core/eop.h"
#include "core/frames.h"
#include "core/rotation.h"
#include "core/time.h"
#include "core/warnings.h"

namespace starref {

enum class SampleValue { kNone, kQuaternion, kLatitude, kLongitude, kAltitude, kRoll, kPitch, kYaw };

// Latitude in [−90, 90], longitude and height in the ranges of frames.h, all finite.
absl::StatusOr<GeodeticPosition> PositionFromDegrees(double lat_deg, double lon_deg, double alt_m,
                                                     SampleValue* bad = nullptr);

// Roll, pitch, yaw (degrees, ZYX of design §2): finite, pitch in [−90, 90].
absl::StatusOr<Eigen::Quaterniond> AttitudeFromEulerDegrees(double roll_deg, double pitch_deg, double yaw_deg,
                                                            SampleValue* bad = nullptr);

// How far from 1 the norm of a quaternion printed as text may be, by the fewest decimal places
// among its four components (design §9): max(1e-6, min(4·10^-d, 4e-4)). Rounding each component
// to d places moves the norm by at most 2·10^-d; twice that is still rounding, while 4e-4 stays
// far below a corrupted sample.
double QuaternionNormTolerance(int fewest_decimals);

// The components to pass on to a receiver that checks the norm to kUnitNormTolerance (a file's
// quaternion sent to the server): as given when they pass it, so that both sides compute from the
// same numbers, else `normalised` (accepted here under a file's looser tolerance).
std::array<double, 4> ComponentsForUnitNormCheck(const std::array<double, 4>& as_given_wxyz,
                                                 const Eigen::Quaterniond& normalised);

// q_is as [w, x, y, z]: finite, a norm within `norm_tolerance` of 1; normalised.
absl::StatusOr<IhdstSample> IhdstSampleFromValues(TaiTime t, const std::array<double, 4>& q_is_wxyz, bool valid,
                                                  double norm_tolerance = kUnitNormTolerance,
                                                  SampleValue* bad = nullptr);

// An INS sample's values: the attitude either as roll, pitch, yaw in degrees or as q_ng [w, x, y, z].
struct InsValues {
  TaiTime t;
  double lat_deg = 0, lon_deg = 0, alt_m = 0;
  bool euler = false;
  std::array<double, 4> attitude{};  // roll_deg, pitch_deg, yaw_deg (and unused), or q_ng w, x, y, z
  double quaternion_norm_tolerance = kUnitNormTolerance;
};
absl::StatusOr<InsSample> InsSampleFromValues(const InsValues& values, SampleValue* bad = nullptr);

// A sample to convert to the navigation frame (convert, ConvertReference): where and when, and
// optionally the tracker's q_is.
struct ReferenceSample {
  TaiTime t;
  GeodeticPosition position;
  std::optional<Eigen::Quaterniond> q_is;
  Eigen::Vector3d velocity_ned_mps = Eigen::Vector3d::Zero();  // read by the aberration's vehicle term
  EopConstants per_sample_eop;                                 // overrides the table and the constants for this sample
};
absl::StatusOr<ReferenceSample> ReferenceSampleFromValues(TaiTime t, double lat_deg, double lon_deg, double alt_m,
                                                          const std::optional<std::array<double, 4>>& q_is_wxyz,
                                                          double norm_tolerance = kUnitNormTolerance,
                                                          SampleValue* bad = nullptr);

// q_ni (R = C_i^n) and, where q_is was given, q_ns = q_ni ⊗ q_is (with the converter's aberration
// correction of q_is, whose size goes to aberration_rad). Both canonical (w ≥ 0).
struct ReferenceAttitudes {
  Eigen::Quaterniond q_ni;
  std::optional<Eigen::Quaterniond> q_ns;
  std::optional<double> aberration_rad;
};
absl::StatusOr<ReferenceAttitudes> ConvertReferenceSample(ReferenceConverter& converter,
                                                          const EarthOrientationProvider& eop,
                                                          const ReferenceSample& sample, Warnings* warnings);

}  // namespace starref

#endif  // STARREF_CORE_SAMPLES_H_
