#include "core/samples.h"

#include <algorithm>
#include <cmath>

#include "core/checks.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

absl::Status Blame(SampleValue value, const absl::Status& status, SampleValue* bad) {
  if (!status.ok() && bad != nullptr) *bad = value;
  return status;
}

}  // namespace

absl::StatusOr<GeodeticPosition> PositionFromDegrees(double lat_deg, double lon_deg, double alt_m, SampleValue* bad) {
  // The messages are formatted only for an error: this runs for every INS sample.
  const bool ok = lat_deg >= -90 && lat_deg <= 90 && lon_deg >= kMinLongitudeDeg && lon_deg < kMaxLongitudeDeg &&
                  alt_m >= kMinAltitudeM && alt_m <= kMaxAltitudeM;  // false for NaN too
  if (!ok) {
    RETURN_IF_ERROR(Blame(SampleValue::kLatitude, CheckInRange(lat_deg, -90, 90, "lat_deg"), bad));
    RETURN_IF_ERROR(Blame(SampleValue::kLongitude,
                          CheckInHalfOpenRange(lon_deg, kMinLongitudeDeg, kMaxLongitudeDeg, "lon_deg"), bad));
    RETURN_IF_ERROR(Blame(SampleValue::kAltitude, CheckInRange(alt_m, kMinAltitudeM, kMaxAltitudeM, "alt_m"), bad));
  }
  return GeodeticPosition{lat_deg * kDegToRad, lon_deg * kDegToRad, alt_m};
}

absl::StatusOr<Eigen::Quaterniond> AttitudeFromEulerDegrees(double roll_deg, double pitch_deg, double yaw_deg,
                                                            SampleValue* bad) {
  RETURN_IF_ERROR(Blame(SampleValue::kRoll, CheckFinite(roll_deg, "roll_deg"), bad));
  RETURN_IF_ERROR(Blame(SampleValue::kPitch, CheckInRange(pitch_deg, -90, 90, "pitch_deg"), bad));
  RETURN_IF_ERROR(Blame(SampleValue::kYaw, CheckFinite(yaw_deg, "yaw_deg"), bad));
  return QuaternionFromEuler({roll_deg * kDegToRad, pitch_deg * kDegToRad, yaw_deg * kDegToRad});
}

double QuaternionNormTolerance(int fewest_decimals) {
  return std::max(kUnitNormTolerance, std::min(4 * std::pow(10.0, -fewest_decimals), 4e-4));
}

std::array<double, 4> ComponentsForUnitNormCheck(const std::array<double, 4>& q, const Eigen::Quaterniond& normalised) {
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(norm - 1) <= kUnitNormTolerance) return q;
  return {normalised.w(), normalised.x(), normalised.y(), normalised.z()};
}

absl::StatusOr<IhdstSample> IhdstSampleFromValues(TaiTime t, const std::array<double, 4>& q, bool valid,
                                                  double norm_tolerance, SampleValue* bad) {
  absl::StatusOr<Eigen::Quaterniond> q_is = NormalizedUnitQuaternion(q[0], q[1], q[2], q[3], "q_is", norm_tolerance);
  RETURN_IF_ERROR(Blame(SampleValue::kQuaternion, q_is.status(), bad));
  return IhdstSample{.t = t, .q_is = *q_is, .valid = valid};
}

absl::StatusOr<InsSample> InsSampleFromValues(const InsValues& v, SampleValue* bad) {
  InsSample s;
  s.t = v.t;
  ASSIGN_OR_RETURN(s.position, PositionFromDegrees(v.lat_deg, v.lon_deg, v.alt_m, bad));
  const std::array<double, 4>& a = v.attitude;
  if (v.euler) {
    ASSIGN_OR_RETURN(s.q_ng, AttitudeFromEulerDegrees(a[0], a[1], a[2], bad));
  } else {
    absl::StatusOr<Eigen::Quaterniond> q_ng =
        NormalizedUnitQuaternion(a[0], a[1], a[2], a[3], "q_ng", v.quaternion_norm_tolerance);
    RETURN_IF_ERROR(Blame(SampleValue::kQuaternion, q_ng.status(), bad));
    s.q_ng = *q_ng;
  }
  return s;
}

absl::StatusOr<ReferenceSample> ReferenceSampleFromValues(TaiTime t, double lat_deg, double lon_deg, double alt_m,
                                                          const std::optional<std::array<double, 4>>& q,
                                                          double norm_tolerance, SampleValue* bad) {
  ReferenceSample s;
  s.t = t;
  ASSIGN_OR_RETURN(s.position, PositionFromDegrees(lat_deg, lon_deg, alt_m, bad));
  if (q) {
    absl::StatusOr<Eigen::Quaterniond> q_is =
        NormalizedUnitQuaternion((*q)[0], (*q)[1], (*q)[2], (*q)[3], "q_is", norm_tolerance);
    RETURN_IF_ERROR(Blame(SampleValue::kQuaternion, q_is.status(), bad));
    s.q_is = *q_is;
  }
  return s;
}

absl::StatusOr<ReferenceAttitudes> ConvertReferenceSample(ReferenceConverter& converter,
                                                          const EarthOrientationProvider& eop,
                                                          const ReferenceSample& sample, Warnings* warnings) {
  ASSIGN_OR_RETURN(const EarthOrientation eo, eop.At(sample.t, sample.per_sample_eop, warnings));
  ReferenceAttitudes out;
  const Eigen::Quaterniond q_ni = converter.Qni(sample.t, sample.position, eo);
  out.q_ni = Canonical(q_ni);
  if (sample.q_is) {
    if (converter.aberration().any()) {
      double size = 0;
      out.q_ns = Canonical(
          converter.Qns(sample.t, sample.position, eo, *sample.q_is, sample.velocity_ned_mps, &size, warnings));
      out.aberration_rad = size;
    } else {
      out.q_ns = Canonical(q_ni * *sample.q_is);
    }
  }
  return out;
}

}  // namespace starref
