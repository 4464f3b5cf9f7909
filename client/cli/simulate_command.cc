#include "client/cli/simulate_command.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "core/version.h"
#include "formats/json_columns.h"
#include "formats/time_scale_header.h"

namespace starref {
namespace {

std::string JsonNumber(double v) { return absl::StrFormat("%.17g", v); }

std::string Q(const Eigen::Quaterniond& q) {
  return absl::StrFormat("%.15f,%.15f,%.15f,%.15f", q.w(), q.x(), q.y(), q.z());
}

std::string AnglesJson(const Eigen::Vector3d& rad) {
  return absl::StrCat("{\"roll\": ", JsonNumber(rad[0] * kRadToDeg), ", \"pitch\": ", JsonNumber(rad[1] * kRadToDeg),
                      ", \"yaw\": ", JsonNumber(rad[2] * kRadToDeg), "}");
}

// The drawn ψ(t)'s mean and spread per navigation axis over the flight (what Y₀ takes, and what
// the INS's error after compensation should show).
std::string SlowErrorJson(const SimulationConfig& c) {
  const InsErrorRealisation psi(c.ins_error, c.duration_s + 1, c.seed);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), m2 = Eigen::Vector3d::Zero();
  int64_t n = 0;
  for (double t = 0; t <= c.duration_s; t += 0.1) {
    const Eigen::Vector3d v = psi.At(t);
    ++n;
    const Eigen::Vector3d d = v - mean;
    mean += d / static_cast<double>(n);
    m2 += d.cwiseProduct(v - mean);
  }
  const Eigen::Vector3d std = n > 1 ? Eigen::Vector3d((m2 / static_cast<double>(n - 1)).cwiseSqrt()) : Eigen::Vector3d::Zero();
  const auto axes = [](const Eigen::Vector3d& v) {
    return absl::StrCat("{\"tilt_north\": ", JsonNumber(v[0] * kRadToDeg), ", \"tilt_east\": ",
                        JsonNumber(v[1] * kRadToDeg), ", \"heading\": ", JsonNumber(v[2] * kRadToDeg), "}");
  };
  return absl::StrCat("{\"mean\": ", axes(mean), ", \"std\": ", axes(std), "}");
}

}  // namespace

absl::Status RunSimulate(const SimulationConfig& c, const SimulateOutput& output, const EarthOrientationProvider& eop) {
  std::error_code ec;
  std::filesystem::create_directories(output.dir, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrFormat("%s: cannot create: %s", output.dir, ec.message()));
  ASSIGN_OR_RETURN(const SimulatedFlight flight, SimulateFlight(c, &eop));
  const auto time_text = [&](TaiTime t) -> absl::StatusOr<std::string> {
    ASSIGN_OR_RETURN(const int64_t ns, FromTai(output.time_scale, t, nullptr));
    return FormatDecimalSeconds(ns);
  };
  const std::string scale_name(TimeScaleName(output.time_scale));
  const std::string orientation_line = absl::StrCat("# earth_orientation: ", output.earth_orientation, "\n");
  {
    std::ofstream f(output.dir + "/ihdst.csv");
    if (!f) return absl::PermissionDeniedError(absl::StrFormat("%s/ihdst.csv: cannot write", output.dir));
    f << "# simulated by starref simulate: IHDST q_is (Hamilton, scalar first), time = " << scale_name
      << " seconds since the scale's epoch\n"
      << CsvPreamble(output.time_scale) << "\n" << orientation_line << "time,qw,qx,qy,qz\n";
    for (const IhdstSample& s : flight.ihdst) {
      ASSIGN_OR_RETURN(const std::string t, time_text(s.t));
      f << t << ',' << Q(s.q_is) << '\n';
    }
  }
  {
    std::ofstream f(output.dir + "/ins.csv");
    if (!f) return absl::PermissionDeniedError(absl::StrFormat("%s/ins.csv: cannot write", output.dir));
    f << "# simulated by starref simulate: INS attitude of g relative to n', time = " << scale_name
      << " seconds since the scale's epoch\n"
      << CsvPreamble(output.time_scale) << "\n" << orientation_line;
    f << (output.ins_quaternion ? "time,qw,qx,qy,qz,lat_deg,lon_deg,alt_m\n"
                                : "time,roll_deg,pitch_deg,yaw_deg,lat_deg,lon_deg,alt_m\n");
    for (const InsSample& s : flight.ins) {
      ASSIGN_OR_RETURN(const std::string t, time_text(s.t));
      std::string attitude;
      if (output.ins_quaternion) {
        attitude = Q(s.q_ng);
      } else {
        const EulerZyx e = EulerFromQuaternion(s.q_ng);
        attitude = absl::StrFormat("%.10f,%.10f,%.10f", e.roll * kRadToDeg, e.pitch * kRadToDeg, e.yaw * kRadToDeg);
      }
      f << t << ',' << attitude
        << absl::StrFormat(",%.10f,%.10f,%.3f\n", s.position.lat_rad * kRadToDeg, s.position.lon_rad * kRadToDeg,
                           s.position.alt_m);
    }
  }
  std::vector<EstimationEpoch> noise_free;
  SimulationConfig exact = c;
  exact.noise_free = true;
  SimulateEpochs(exact, &noise_free);
  const CramerRaoBound crlb = ComputeCramerRaoBound(noise_free, flight.q_sg, flight.q_nnp, c.noise);
  int64_t outliers = 0;
  for (bool o : flight.ihdst_outlier) outliers += o;
  std::ofstream f(output.dir + "/truth.json");
  if (!f) return absl::PermissionDeniedError(absl::StrFormat("%s/truth.json: cannot write", output.dir));
  const EulerZyx x = EulerFromQuaternion(flight.q_sg), y = EulerFromQuaternion(flight.q_nnp);
  // UT1 − UTC over the flight, a minute apart (it changes by about 2 ms a day).
  double dut1_min = INFINITY, dut1_max = -INFINITY;
  for (double s = 0; s <= c.duration_s + 60; s += 60) {
    const TaiTime t{c.start.ns + static_cast<int64_t>(std::min(s, c.duration_s) * 1e9)};
    const absl::StatusOr<EarthOrientation> eo = eop.At(t, nullptr);
    const absl::StatusOr<UtcDayTime> day = UtcFromTai(t, nullptr);
    if (!eo.ok() || !day.ok()) continue;
    const absl::StatusOr<double> leap = TaiMinusUtcSeconds(day->mjd, nullptr);
    if (!leap.ok()) continue;
    const double dut1 = eo->ut1_minus_tai_s + *leap;
    dut1_min = std::min(dut1_min, dut1);
    dut1_max = std::max(dut1_max, dut1);
  }
  const std::string orientation_json =
      absl::StrCat("{\"source\": ", JsonString(output.earth_orientation), ", \"ut1_minus_utc_s\": [",
                   JsonNumber(dut1_min), ", ", JsonNumber(dut1_max), "]}");
  f << "{\n \"written_by\": " << JsonString(kVersionLine)
    << ",\n \"time_scale\": " << JsonString(absl::AsciiStrToUpper(scale_name))
    << ",\n \"model\": " << JsonString(FrameModelName(c.frame_model)) << ",\n \"seed\": " << c.seed
    << ",\n \"profile\": " << JsonString(SimProfileName(c.profile))
    << ",\n \"earth_orientation\": " << orientation_json
    << ",\n \"start_utc\": " << JsonString(FormatIsoUtc(c.start)) << ",\n \"duration_s\": " << JsonNumber(c.duration_s)
    << ",\n \"installation_error_deg\": " << AnglesJson({x.roll, x.pitch, x.yaw})
    << ",\n \"misalignment_error_deg\": " << AnglesJson({y.roll, y.pitch, y.yaw})
    << ",\n \"crlb_installation_deg\": " << AnglesJson(crlb.x_euler_sigma_rad)
    << ",\n \"crlb_misalignment_deg\": " << AnglesJson(crlb.y_euler_sigma_rad) << ",\n \"st_noise_arcsec\": ["
    << JsonNumber(c.noise.ihdst_cross_rad * kRadToArcsec) << ", " << JsonNumber(c.noise.ihdst_about_rad * kRadToArcsec)
    << "],\n \"ins_noise_deg\": [" << JsonNumber(c.noise.ins_euler_rad[0] * kRadToDeg) << ", "
    << JsonNumber(c.noise.ins_euler_rad[1] * kRadToDeg) << ", " << JsonNumber(c.noise.ins_euler_rad[2] * kRadToDeg)
    << "],\n \"ins_error_model\": " << JsonString(FormatInsErrorModel(c.ins_error)) << ",\n \"ins_slow_error_deg\": "
    << SlowErrorJson(c) << ",\n \"ins_time_offset_s\": " << JsonNumber(c.ins_time_offset_s) << ",\n \"st_outliers\": " << outliers
    << ",\n \"st_epochs\": " << flight.ihdst.size() << ",\n \"ins_samples\": " << flight.ins.size() << "\n}\n";
  if (!f) return absl::DataLossError(absl::StrFormat("%s/truth.json: write failed", output.dir));
  return absl::OkStatus();
}

}  // namespace starref
