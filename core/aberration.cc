#include "core/aberration.h"

#include <cmath>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "erfa.h"
#include "erfam.h"

namespace starref {
namespace {

constexpr double kSpeedOfLightMps = ERFA_CMPS;
constexpr double kAuPerDayToMps = ERFA_DAU / ERFA_DAYSEC;
// IERS Conventions (2010) nominal mean angular velocity of the Earth, rad/s.
constexpr double kEarthRotationRadPerS = 7.292115e-5;

}  // namespace

absl::StatusOr<AberrationTerms> ParseAberrationTerms(absl::string_view text) {
  AberrationTerms terms;
  const std::string lower = absl::AsciiStrToLower(text);
  if (lower.empty() || lower == "none") return terms;
  if (lower == "all") return AberrationTerms{true, true, true};
  for (absl::string_view part : absl::StrSplit(lower, ',')) {
    part = absl::StripAsciiWhitespace(part);
    if (part == "annual") {
      terms.annual = true;
    } else if (part == "diurnal") {
      terms.diurnal = true;
    } else if (part == "vehicle") {
      terms.vehicle = true;
    } else {
      return absl::InvalidArgumentError(
          absl::StrFormat("aberration = \"%s\"; must be none, all, or a comma-separated list of annual, diurnal, "
                          "vehicle",
                          text));
    }
  }
  return terms;
}

std::string FormatAberrationTerms(const AberrationTerms& t) {
  std::vector<std::string> parts;
  if (t.annual) parts.push_back("annual");
  if (t.diurnal) parts.push_back("diurnal");
  if (t.vehicle) parts.push_back("vehicle");
  return parts.empty() ? "none" : absl::StrJoin(parts, ",");
}

ObserverMotion EarthMotion(TaiTime t, bool annual, Warnings* warnings) {
  ObserverMotion motion;
  // TDB − TT is below 2 ms: TT stands in for TDB here (a velocity error below 1e-9 of itself).
  const JulianDate tt = TtJulianDate(t);
  double pvh[2][3], pvb[2][3];
  const int status = eraEpv00(tt.jd1, tt.jd2, pvh, pvb);
  if (status != 0 && warnings != nullptr) {
    warnings->Add("the Earth's ephemeris (eraEpv00) is only accurate from 1900 to 2100");
  }
  motion.sun_distance_au = std::sqrt(pvh[0][0] * pvh[0][0] + pvh[0][1] * pvh[0][1] + pvh[0][2] * pvh[0][2]);
  if (annual) {
    motion.velocity_gcrs_mps = Eigen::Vector3d(pvb[1][0], pvb[1][1], pvb[1][2]) * kAuPerDayToMps;
  }
  return motion;
}

Eigen::Vector3d DiurnalVelocityEcef(const Eigen::Vector3d& ecef_m) {
  return Eigen::Vector3d(0, 0, kEarthRotationRadPerS).cross(ecef_m);
}

void AddEarthFixedVelocity(const Eigen::Vector3d& velocity_ecef_mps, const Eigen::Quaterniond& q_ei,
                           ObserverMotion* motion) {
  motion->velocity_gcrs_mps += q_ei.conjugate() * velocity_ecef_mps;
}

Eigen::Quaterniond CorrectStellarAberration(const Eigen::Quaterniond& q_is_reported, const ObserverMotion& motion) {
  const Eigen::Vector3d v = motion.velocity_gcrs_mps / kSpeedOfLightMps;
  if (v.squaredNorm() == 0) return q_is_reported;
  const Eigen::Vector3d boresight = q_is_reported * Eigen::Vector3d::UnitZ();
  double pnat[3] = {boresight.x(), boresight.y(), boresight.z()};
  double vv[3] = {v.x(), v.y(), v.z()};
  double ppr[3];
  eraAb(pnat, vv, motion.sun_distance_au, std::sqrt(1.0 - v.squaredNorm()), ppr);
  const Eigen::Vector3d apparent(ppr[0], ppr[1], ppr[2]);
  // The smallest rotation from b̂ to ab(b̂): about b̂ × ab(b̂), none about the boresight.
  const Eigen::Quaterniond r = Eigen::Quaterniond::FromTwoVectors(boresight, apparent.normalized());
  return (r * q_is_reported).normalized();
}

}  // namespace starref
