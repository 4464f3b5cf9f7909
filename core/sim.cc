#include "core/sim.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

constexpr double kGravity = 9.80665;
constexpr double kWgs84A = 6378137.0;
constexpr double kWgs84E2 = 6.69437999014e-3;

// Yaw of the figure-8: alternate turns of up to 5°/s, period 80 s.
double AircraftYawRate(double t) { return 5.0 * kDegToRad * std::sin(2 * kPi * t / 80.0); }
double AircraftYaw(double t) {
  return 40 * kDegToRad + 5.0 * kDegToRad * 80.0 / (2 * kPi) * (1 - std::cos(2 * kPi * t / 80.0));
}

// 0 outside [begin, end], 1 inside, with smooth (C¹) ramps of `ramp` seconds at both ends.
double SmoothWindow(double t, double begin, double end, double ramp) {
  const auto step = [](double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3 - 2 * x);
  };
  return step((t - begin) / ramp) * step((end - t) / ramp);
}

EulerZyx ProfileEuler(SimProfile profile, double t, double speed) {
  switch (profile) {
    case SimProfile::kConstant: return {2 * kDegToRad, 3 * kDegToRad, 40 * kDegToRad};
    case SimProfile::kYawOnly: return {0, 0, AircraftYaw(t)};
    case SimProfile::kPitchOnly: return {0, 6 * kDegToRad * std::sin(2 * kPi * t / 23), 40 * kDegToRad};
    case SimProfile::kDither:
      return {0.1 * kDegToRad * std::sin(2 * kPi * t / 7.0), 0.1 * kDegToRad * std::sin(2 * kPi * t / 11.0),
              AircraftYaw(t)};
    case SimProfile::kAircraft: {
      // Climb for the first 30 s, then level with a pitch oscillation; coordinated banking in the
      // turns; from 200 to 230 s a sideward (flat, rudder) segment with the wings level.
      const double climb = 6 * kDegToRad * SmoothWindow(t, -10, 30, 10);
      const double pitch = climb + 3 * kDegToRad * std::sin(2 * kPi * t / 23);
      // The sideward segment fades in and out over 5 s so that the attitude stays smooth.
      const double w = SmoothWindow(t, 200, 230, 5);
      const double bank = std::atan(speed * AircraftYawRate(t) / kGravity);
      const double roll = (1 - w) * bank + w * 2 * kDegToRad * std::sin(2 * kPi * t / 5);
      const double yaw = AircraftYaw(t) + w * 8 * kDegToRad * std::sin(2 * kPi * (t - 200) / 6);
      return {roll, pitch, yaw};
    }
  }
  return {};
}

// Position along the track, integrated at `step` seconds with the heading = the profile's yaw.
class Track {
 public:
  Track(SimProfile profile, const GeodeticPosition& start, double speed, double duration, double step) : step_(step) {
    GeodeticPosition p = start;
    const int n = static_cast<int>(std::ceil(duration / step)) + 3;
    points_.reserve(n);
    for (int k = 0; k < n; ++k) {
      points_.push_back(p);
      const double psi = ProfileEuler(profile, k * step, speed).yaw;
      const double s2 = std::sin(p.lat_rad) * std::sin(p.lat_rad);
      const double rn = kWgs84A / std::sqrt(1 - kWgs84E2 * s2);
      const double rm = rn * (1 - kWgs84E2) / (1 - kWgs84E2 * s2);
      p.lat_rad += speed * std::cos(psi) * step / (rm + p.alt_m);
      p.lon_rad += speed * std::sin(psi) * step / ((rn + p.alt_m) * std::cos(p.lat_rad));
      p.alt_m += speed * std::sin(ProfileEuler(profile, k * step, speed).pitch) * step;
    }
  }
  GeodeticPosition At(double t) const {
    const double x = std::clamp(t / step_, 0.0, static_cast<double>(points_.size() - 2));
    const size_t k = static_cast<size_t>(x);
    return InterpolatePosition(points_[k], points_[k + 1], x - k);
  }

 private:
  double step_;
  std::vector<GeodeticPosition> points_;
};

Eigen::Quaterniond Flip(const Eigen::Quaterniond& q) { return {-q.w(), -q.x(), -q.y(), -q.z()}; }

// Random unit axis.
Eigen::Vector3d RandomAxis(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

Eigen::Quaterniond IhdstNoise(const NoiseModel& noise, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  return ExpSo3({noise.ihdst_cross_rad * n(rng), noise.ihdst_cross_rad * n(rng), noise.ihdst_about_rad * n(rng)});
}

Eigen::Quaterniond InsWithNoise(const Eigen::Quaterniond& q_npg, const NoiseModel& noise, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  EulerZyx e = EulerFromQuaternion(q_npg);
  e.roll += noise.ins_euler_rad[0] * n(rng);
  e.pitch += noise.ins_euler_rad[1] * n(rng);
  e.yaw += noise.ins_euler_rad[2] * n(rng);
  return QuaternionFromEuler(e);
}

}  // namespace

absl::StatusOr<SimProfile> ParseSimProfile(absl::string_view name) {
  if (name == "aircraft") return SimProfile::kAircraft;
  if (name == "yaw-only") return SimProfile::kYawOnly;
  if (name == "constant") return SimProfile::kConstant;
  if (name == "dither") return SimProfile::kDither;
  if (name == "pitch-only") return SimProfile::kPitchOnly;
  return absl::InvalidArgumentError(
      absl::StrFormat("profile = \"%s\"; must be aircraft, yaw-only, constant, dither or pitch-only", name));
}

absl::string_view SimProfileName(SimProfile p) {
  switch (p) {
    case SimProfile::kAircraft: return "aircraft";
    case SimProfile::kYawOnly: return "yaw-only";
    case SimProfile::kConstant: return "constant";
    case SimProfile::kDither: return "dither";
    case SimProfile::kPitchOnly: return "pitch-only";
  }
  return "unknown";
}

SimulationConfig PaperExperiment(int noise_factor, uint64_t seed) {
  SimulationConfig c;
  c.installation = {0.4572 * kDegToRad, -0.0146 * kDegToRad, 0.3003 * kDegToRad};
  c.misalignment = {-0.0782 * kDegToRad, 0.4157 * kDegToRad, 0.2922 * kDegToRad};
  c.noise.ihdst_cross_rad = c.noise.ihdst_about_rad = 5.0 * noise_factor * kArcsecToRad;
  c.noise.ins_euler_rad = Eigen::Vector3d::Constant(0.01 * noise_factor * kDegToRad);
  c.seed = seed;
  return c;
}

Eigen::Quaterniond ProfileAttitude(SimProfile profile, double t_s, double speed_mps) {
  return QuaternionFromEuler(ProfileEuler(profile, t_s, speed_mps));
}

InsErrorRealisation::InsErrorRealisation(const InsErrorModel& model, double duration_s, uint64_t seed) {
  if (!model.HasProcess() || !(duration_s > 0)) return;
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> phase(0, 2 * kPi);
  const size_t steps = static_cast<size_t>(std::ceil(duration_s / kStepS)) + 2;
  const double omega = 2 * kPi / kSchulerPeriodS;
  const Eigen::Vector2d phi0(phase(rng), phase(rng));
  Eigen::Vector3d gm;
  for (int a = 0; a < 3; ++a) gm[a] = model.gm_sigma_rad[a] * n(rng);
  psi_.reserve(steps);
  for (size_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * kStepS;
    Eigen::Vector3d psi = gm;
    for (int a = 0; a < 2; ++a) psi[a] += model.schuler_amplitude_rad[a] * std::sin(omega * t + phi0[a]);
    psi_.push_back(psi);
    for (int a = 0; a < 3; ++a) {
      const double f = std::exp(-kStepS / model.gm_tau_s[a]);
      gm[a] = f * gm[a] + model.gm_sigma_rad[a] * std::sqrt(1 - f * f) * n(rng);
    }
  }
}

Eigen::Vector3d InsErrorRealisation::At(double t_s) const {
  if (psi_.empty()) return Eigen::Vector3d::Zero();
  const double x = std::clamp(t_s / kStepS, 0.0, static_cast<double>(psi_.size() - 1));
  const size_t k = std::min(static_cast<size_t>(x), psi_.size() - 2);
  const double f = x - static_cast<double>(k);
  return (1 - f) * psi_[k] + f * psi_[k + 1];
}

absl::StatusOr<SimulatedFlight> SimulateFlight(const SimulationConfig& c, const EarthOrientationProvider* eop) {
  if (!(c.duration_s > 0) || !(c.ihdst_rate_hz > 0) || !(c.ins_rate_hz > 0)) {
    return absl::InvalidArgumentError("simulation: duration and rates must be positive");
  }
  RETURN_IF_ERROR(c.noise.Validate());
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  SimulatedFlight f;
  f.q_sg = QuaternionFromEuler(c.installation);
  f.q_nnp = QuaternionFromEuler(c.misalignment);
  const double ins_step = 1.0 / c.ins_rate_hz;
  const Track track(c.profile, c.start_position, c.speed_mps, c.duration_s + 1, ins_step / 4);
  const auto rel = [&](TaiTime t) { return t.SecondsSince(c.start); };

  const int64_t n_ins = static_cast<int64_t>(std::floor(c.duration_s * c.ins_rate_hz)) + 1;
  const InsErrorRealisation psi(c.ins_error, c.duration_s + 1, c.seed);
  for (int64_t k = 0; k < n_ins; ++k) {
    const TaiTime u{c.start.ns + std::llround(k * ins_step * 1e9)};
    const double truth_t = rel(u) + c.ins_time_offset_s;  // stamped u, describes u + τ
    const Eigen::Quaterniond q_npg =
        f.q_nnp.conjugate() * ExpSo3(-psi.At(truth_t)) * ProfileAttitude(c.profile, truth_t, c.speed_mps);
    Eigen::Quaterniond reported = c.noise_free ? q_npg : InsWithNoise(q_npg, c.noise, rng);
    if (c.random_signs && uniform(rng) < 0.5) reported = Flip(reported);
    f.ins.push_back({u, reported, track.At(truth_t)});
  }
  ReferenceConverter converter(c.frame_model);
  Warnings ignored;
  const EarthOrientationProvider none(nullptr, {.ut1_minus_utc_s = 0.0, .xp_arcsec = 0.0, .yp_arcsec = 0.0});
  const EarthOrientationProvider& provider = eop != nullptr ? *eop : none;
  const int64_t n_ihdst = static_cast<int64_t>(std::floor((c.duration_s - c.ihdst_phase_s) * c.ihdst_rate_hz)) + 1;
  for (int64_t j = 0; j < n_ihdst; ++j) {
    const TaiTime t{c.start.ns + std::llround((c.ihdst_phase_s + j / c.ihdst_rate_hz) * 1e9)};
    const double ts = rel(t);
    const Eigen::Quaterniond q_ns = ProfileAttitude(c.profile, ts, c.speed_mps) * f.q_sg.conjugate();
    ASSIGN_OR_RETURN(const EarthOrientation eo, provider.At(t, &ignored));
    Eigen::Quaterniond q_is = converter.Qni(t, track.At(ts), eo).conjugate() * q_ns;
    if (!c.noise_free) q_is = q_is * IhdstNoise(c.noise, rng);
    const bool outlier = c.outlier_fraction > 0 && uniform(rng) < c.outlier_fraction;
    if (outlier) q_is = q_is * ExpSo3(RandomAxis(rng) * c.outlier_deg * kDegToRad);
    if (c.random_signs && uniform(rng) < 0.5) q_is = Flip(q_is);
    f.ihdst.push_back({t, q_is.normalized(), true});
    f.ihdst_outlier.push_back(outlier);
  }
  return f;
}

std::vector<EstimationEpoch> SimulateEpochs(const SimulationConfig& c,
                                            std::vector<EstimationEpoch>* noise_free_epochs) {
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  const Eigen::Quaterniond q_sg = QuaternionFromEuler(c.installation);
  const Eigen::Quaterniond q_nnp = QuaternionFromEuler(c.misalignment);
  std::vector<EstimationEpoch> out;
  if (noise_free_epochs != nullptr) noise_free_epochs->clear();
  const int64_t n = static_cast<int64_t>(std::floor(c.duration_s * c.ihdst_rate_hz)) + 1;
  out.reserve(n);
  const InsErrorRealisation psi(c.ins_error, c.duration_s + 1, c.seed);
  for (int64_t j = 0; j < n; ++j) {
    const double t = j / c.ihdst_rate_hz;
    const Eigen::Quaterniond truth = ProfileAttitude(c.profile, t, c.speed_mps);
    const double h = 1e-3;
    const Eigen::Vector3d rate = LogSo3(ProfileAttitude(c.profile, t - h, c.speed_mps).conjugate() *
                                        ProfileAttitude(c.profile, t + h, c.speed_mps)) /
                                 (2 * h);
    const Eigen::Quaterniond q_ns = truth * q_sg.conjugate();
    const Eigen::Quaterniond q_b_true = q_nnp.conjugate() * ExpSo3(-psi.At(t + c.ins_time_offset_s)) *
                                        ProfileAttitude(c.profile, t + c.ins_time_offset_s, c.speed_mps);
    Eigen::Quaterniond a = q_ns, b = q_b_true;
    if (!c.noise_free) {
      a = a * IhdstNoise(c.noise, rng);
      b = InsWithNoise(b, c.noise, rng);
    }
    if (c.outlier_fraction > 0 && uniform(rng) < c.outlier_fraction) {
      a = a * ExpSo3(RandomAxis(rng) * c.outlier_deg * kDegToRad);
    }
    if (c.random_signs && uniform(rng) < 0.5) a = Flip(a);
    if (c.random_signs && uniform(rng) < 0.5) b = Flip(b);
    const int64_t t_ns = c.start.ns + std::llround(t * 1e9);
    out.push_back(MakeEstimationEpoch(t_ns, a, b, rate, c.noise));
    if (noise_free_epochs != nullptr) {
      noise_free_epochs->push_back(MakeEstimationEpoch(t_ns, q_ns, q_b_true, rate, c.noise));
    }
  }
  return out;
}

}  // namespace starref
