#include "client/cli/cli_options.h"

#include <cmath>
#include <filesystem>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/aem_reader.h"
#include "formats/file_util.h"
#include "formats/time_scale_header.h"

// Empty: not given (gps, unless a file declares its own).
ABSL_FLAG(std::string, time_scale, "",
          "time scale of the input times: gps, tai, utc or tt [gps] (a file's own \"# time_scale: X\" line is "
          "read; a contradicting --time-scale is refused)");
ABSL_FLAG(std::string, ihdst_time_scale, "", "time scale of the IHDST file's times (default: --time-scale)");
ABSL_FLAG(std::string, ins_time_scale, "", "time scale of the INS file's times (default: --time-scale)");
ABSL_FLAG(std::string, frame_model, "iau2006", "inertial to Earth model: iau2006 or paper");
ABSL_FLAG(std::string, eop, "", "IERS Earth orientation file (14 C04 or finals2000A)");
ABSL_FLAG(std::string, eop_outside, "nearest",
          "for times outside the --eop table: nearest (warn, use the nearest row) or error");
ABSL_FLAG(std::string, dut1, "", "constant UT1-UTC in seconds (overrides the table)");
ABSL_FLAG(std::string, xp, "", "constant polar motion x in arcseconds (overrides the table)");
ABSL_FLAG(std::string, yp, "", "constant polar motion y in arcseconds (overrides the table)");
ABSL_FLAG(std::string, aberration, "none",
          "correct q_is for stellar aberration: none, all, or any of annual,diurnal,vehicle");
ABSL_FLAG(std::string, ihdst_noise_arcsec, "1,10",
          "IHDST noise 1-sigma, arcsec: CROSS (about x, y),ABOUT (about the boresight)");
ABSL_FLAG(std::string, ins_noise_deg, "0.01,0.01,0.01", "INS noise 1-sigma per Euler angle, deg: R,P,Y");
ABSL_FLAG(std::string, method, "mle", "estimator: mle or cls");
ABSL_FLAG(std::string, ins_error_model, "auto",
          "the INS's slow error: auto (fit it from the data), none (white noise only) or "
          "gm:SIGMA_DEG/TAU_S[,schuler:AMP_DEG] (a Gauss-Markov process on each navigation axis, a Schuler "
          "oscillation on the tilt); --ins-noise-deg is then its white part (mle only)");
ABSL_FLAG(std::string, ins_spec, "",
          "judge the INS against its specification: heading=DEG,tilt=DEG[,level=1sigma|95%] (tilt: roll and pitch "
          "each)");
ABSL_FLAG(bool, estimate_time_offset, false, "estimate the INS-IHDST clock offset (mle only)");
ABSL_FLAG(bool, estimate_clock_drift, false,
          "with --estimate-time-offset: estimate its drift too, tau(t) = tau0 + kappa (t - t_mid), an INS clock "
          "running fast or slow (mle only; the summary's clock_drift_ppm)");
ABSL_FLAG(double, time_offset_s, 0, "INS clock offset tau: the INS sample stamped t is the instant t+tau");
ABSL_FLAG(double, max_gap_s, 0.05, "largest gap to an INS sample on either side of an IHDST epoch, s");
ABSL_FLAG(double, outlier_sigma, 5, "Mahalanobis gate for IHDST outliers (0 = no rejection)");
ABSL_FLAG(double, time_offset_search_s, 1,
          "search the INS clock offset coarsely over +-S s (rate magnitudes) before refining it; without "
          "--estimate-time-offset an offset found is named when the data fit badly (0: no search)");
// The verdict's thresholds (docs/method.md, "The verdict").
ABSL_FLAG(double, max_chi2_per_dof, 4, "verdict: largest chi2 per degree of freedom of the fit");
ABSL_FLAG(double, max_outlier_fraction, 0.05, "verdict: largest fraction of paired epochs past the outlier gate");
ABSL_FLAG(double, max_misalignment_deg, 2, "verdict: largest INS misalignment |Y|, deg");
ABSL_FLAG(double, max_eop_days_outside, 30, "verdict: how far the flight may reach outside the EOP table, days");
ABSL_FLAG(double, max_time_offset_sigma_s, 0.001, "verdict: largest sigma of an estimated time offset, s");
ABSL_FLAG(int64_t, min_epochs, 100, "verdict: fewest paired epochs");
// How the files' attitude columns were written (core/input_conventions.h; design §9, input conventions).
ABSL_FLAG(std::string, ihdst_quaternion_frame, "q_is",
          "the tracker's quaternion columns hold q_is (the attitude, design section 2) or q_si (its inverse)");
ABSL_FLAG(std::string, ihdst_quaternion_order, "wxyz",
          "the tracker's columns qw,qx,qy,qz hold the scalar first (wxyz) or last (xyzw; JPL: xyzw with q_si)");
ABSL_FLAG(std::string, ins_quaternion_frame, "q_ng", "the INS's quaternion columns hold q_ng or q_gn (its inverse)");
ABSL_FLAG(std::string, ins_quaternion_order, "wxyz", "the INS's quaternion columns hold the scalar first or last");
ABSL_FLAG(std::string, ins_heading, "ned",
          "the INS's yaw column: ned (clockwise from north) or enu (counter-clockwise from east: heading = 90 - yaw)");
ABSL_FLAG(std::string, ins_angle_unit, "deg", "the INS's roll, pitch and yaw columns in deg or rad");
ABSL_FLAG(std::string, ins_frame, "ned",
          "the INS's attitude: ned (body forward-right-down in north-east-down) or enu (right-forward-up in "
          "east-north-up)");
ABSL_FLAG(double, quaternion_norm_tolerance, 0,
          "how far from 1 a file's quaternion norm may be before the row is refused (0: by the decimals printed, "
          "max(1e-6, min(4*10^-d, 4e-4)))");

namespace starref {
namespace {

absl::StatusOr<std::optional<double>> OptionalNumberFlag(const std::string& value, const char* name) {
  if (value.empty()) return std::optional<double>();
  double v = 0;
  if (!absl::SimpleAtod(value, &v) || !std::isfinite(v)) {
    return absl::InvalidArgumentError(absl::StrFormat("--%s = \"%s\"; must be a finite number", name, value));
  }
  return std::optional<double>(v);
}

}  // namespace

absl::StatusOr<std::vector<double>> NumberList(const std::string& text, size_t n, absl::string_view flag) {
  std::vector<double> out;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("--%s = \"%s\"; \"%s\" is not a finite number", flag, text, part));
    }
    out.push_back(v);
  }
  if (out.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--%s = \"%s\"; expected %d comma-separated numbers", flag, text, n));
  }
  return out;
}

absl::StatusOr<TimeScale> TimeScaleFromFlags() {
  ASSIGN_OR_RETURN(const std::optional<TimeScale> given, GivenTimeScaleFromFlags());
  return given.value_or(TimeScale::kGps);
}

absl::StatusOr<std::optional<TimeScale>> GivenTimeScaleFromFlags() {
  const std::string name = absl::GetFlag(FLAGS_time_scale);
  if (name.empty()) return std::optional<TimeScale>();
  ASSIGN_OR_RETURN(const TimeScale scale, ParseTimeScale(name));
  return std::optional<TimeScale>(scale);
}

absl::StatusOr<FileTimeScales> FileTimeScalesFromFlags(const std::string& ihdst_path, const std::string& ins_path) {
  ASSIGN_OR_RETURN(const std::optional<TimeScale> common, GivenTimeScaleFromFlags());
  const auto one = [&](const std::string& path, const std::string& own,
                       const char* own_flag) -> absl::StatusOr<TimeScale> {
    std::optional<TimeScale> own_scale;
    if (!own.empty()) {
      absl::StatusOr<TimeScale> scale = ParseTimeScale(own);
      if (!scale.ok()) return absl::InvalidArgumentError(absl::StrFormat("%s: %s", own_flag, scale.status().message()));
      own_scale = *scale;
    }
    // An AEM names its own TIME_SYSTEM: --time-scale is for CSV files.
    if (IsAemFile(path)) return AemFileTimeScale(path, own_scale, own_flag);
    if (!own_scale) return FileTimeScale(path, common, "--time-scale");
    return FileTimeScale(path, *own_scale, own_flag);
  };
  FileTimeScales s;
  ASSIGN_OR_RETURN(s.ihdst, one(ihdst_path, absl::GetFlag(FLAGS_ihdst_time_scale), "--ihdst-time-scale"));
  ASSIGN_OR_RETURN(s.ins, one(ins_path, absl::GetFlag(FLAGS_ins_time_scale), "--ins-time-scale"));
  return s;
}

absl::StatusOr<FrameModel> FrameModelFromFlags() { return ParseFrameModel(absl::GetFlag(FLAGS_frame_model)); }

absl::StatusOr<AberrationTerms> AberrationFromFlags() { return ParseAberrationTerms(absl::GetFlag(FLAGS_aberration)); }

std::string EopChoice::Identity() const {
  const std::string name = table ? std::filesystem::path(table->source()).filename().string() : "";
  return EarthOrientationSourceText(table ? &*table : nullptr, constants, absl::StrCat("the table ", name));
}

absl::StatusOr<EopChoice> EopFromFlags() {
  EopChoice c;
  ASSIGN_OR_RETURN(c.outside, ParseEopOutsidePolicy(absl::GetFlag(FLAGS_eop_outside)));
  ASSIGN_OR_RETURN(c.constants.ut1_minus_utc_s, OptionalNumberFlag(absl::GetFlag(FLAGS_dut1), "dut1"));
  ASSIGN_OR_RETURN(c.constants.xp_arcsec, OptionalNumberFlag(absl::GetFlag(FLAGS_xp), "xp"));
  ASSIGN_OR_RETURN(c.constants.yp_arcsec, OptionalNumberFlag(absl::GetFlag(FLAGS_yp), "yp"));
  if (const std::string path = absl::GetFlag(FLAGS_eop); !path.empty()) {
    ASSIGN_OR_RETURN(c.table, LoadEopTable(path));
  }
  return c;
}

absl::StatusOr<InputConventions> InputConventionsFromFlags() {
  InputConventions c;
  const std::pair<const char*, std::string> given[] = {
      {"ihdst-quaternion-frame", absl::GetFlag(FLAGS_ihdst_quaternion_frame)},
      {"ihdst-quaternion-order", absl::GetFlag(FLAGS_ihdst_quaternion_order)},
      {"ins-quaternion-frame", absl::GetFlag(FLAGS_ins_quaternion_frame)},
      {"ins-quaternion-order", absl::GetFlag(FLAGS_ins_quaternion_order)},
      {"ins-heading", absl::GetFlag(FLAGS_ins_heading)},
      {"ins-angle-unit", absl::GetFlag(FLAGS_ins_angle_unit)},
      {"ins-frame", absl::GetFlag(FLAGS_ins_frame)},
  };
  for (const auto& [name, value] : given) RETURN_IF_ERROR(SetInputConvention(name, value, &c));
  RETURN_IF_ERROR(ValidateInputConventions(c));
  return c;
}

absl::StatusOr<AssessmentOptions> AssessmentOptionsFromFlags() {
  AssessmentOptions o;
  ASSIGN_OR_RETURN(o.conventions, InputConventionsFromFlags());
  ASSIGN_OR_RETURN(o.frame_model, FrameModelFromFlags());
  ASSIGN_OR_RETURN(o.aberration, AberrationFromFlags());
  ASSIGN_OR_RETURN(o.estimator.method, ParseEstimationMethod(absl::GetFlag(FLAGS_method)));
  ASSIGN_OR_RETURN(const std::vector<double> ihdst,
                   NumberList(absl::GetFlag(FLAGS_ihdst_noise_arcsec), 2, "ihdst-noise-arcsec"));
  ASSIGN_OR_RETURN(const std::vector<double> ins, NumberList(absl::GetFlag(FLAGS_ins_noise_deg), 3, "ins-noise-deg"));
  o.estimator.noise.ihdst_cross_rad = ihdst[0] * kArcsecToRad;
  o.estimator.noise.ihdst_about_rad = ihdst[1] * kArcsecToRad;
  o.estimator.noise.ins_euler_rad = Eigen::Vector3d(ins[0], ins[1], ins[2]) * kDegToRad;
  o.estimator.estimate_time_offset = absl::GetFlag(FLAGS_estimate_time_offset);
  o.estimator.estimate_clock_drift = absl::GetFlag(FLAGS_estimate_clock_drift);
  {
    absl::StatusOr<InsErrorModel> model = ParseInsErrorModel(absl::GetFlag(FLAGS_ins_error_model));
    if (!model.ok()) return absl::InvalidArgumentError(absl::StrCat("--ins-error-model: ", model.status().message()));
    o.estimator.ins_error_model = *model;
  }
  if (const std::string spec = absl::GetFlag(FLAGS_ins_spec); !spec.empty()) {
    ASSIGN_OR_RETURN(o.ins_spec, ParseInsSpec(spec));
  }
  o.alignment.time_offset_s = absl::GetFlag(FLAGS_time_offset_s);
  o.alignment.max_gap_s = absl::GetFlag(FLAGS_max_gap_s);
  // --outlier-sigma 0 turns the rejection off.
  const double outlier_sigma = absl::GetFlag(FLAGS_outlier_sigma);
  o.estimator.outlier_sigma = outlier_sigma == 0 ? std::nullopt : std::optional(outlier_sigma);
  o.time_offset_search_s = absl::GetFlag(FLAGS_time_offset_search_s);
  o.thresholds = {.max_chi2_per_dof = absl::GetFlag(FLAGS_max_chi2_per_dof),
                  .max_outlier_fraction = absl::GetFlag(FLAGS_max_outlier_fraction),
                  .max_misalignment_deg = absl::GetFlag(FLAGS_max_misalignment_deg),
                  .max_eop_days_outside = absl::GetFlag(FLAGS_max_eop_days_outside),
                  .max_time_offset_sigma_s = absl::GetFlag(FLAGS_max_time_offset_sigma_s),
                  .min_epochs = absl::GetFlag(FLAGS_min_epochs)};
  ASSIGN_OR_RETURN(o.time_scale, TimeScaleFromFlags());
  RETURN_IF_ERROR(ValidateAssessmentOptions(o));
  return o;
}

}  // namespace starref

namespace starref {

absl::StatusOr<v1::SessionConfig> SessionConfigFromFlags(const std::string& flight_id) {
  ASSIGN_OR_RETURN(const AssessmentOptions checked, AssessmentOptionsFromFlags());  // validates
  ASSIGN_OR_RETURN(const TimeScale scale, TimeScaleFromFlags());
  v1::SessionConfig c;
  c.set_flight_id(flight_id);
  c.set_time_scale(TimeScaleToProto(scale));
  c.set_frame_model(FrameModelToProto(checked.frame_model));
  ASSIGN_OR_RETURN(const std::vector<double> ihdst,
                   NumberList(absl::GetFlag(FLAGS_ihdst_noise_arcsec), 2, "ihdst-noise-arcsec"));
  ASSIGN_OR_RETURN(const std::vector<double> ins, NumberList(absl::GetFlag(FLAGS_ins_noise_deg), 3, "ins-noise-deg"));
  v1::NoiseModel* n = c.mutable_noise();
  n->set_ihdst_cross_arcsec(ihdst[0]);
  n->set_ihdst_about_arcsec(ihdst[1]);
  n->set_ins_roll_deg(ins[0]);
  n->set_ins_pitch_deg(ins[1]);
  n->set_ins_yaw_deg(ins[2]);
  v1::EstimatorOptions* e = c.mutable_estimator();
  e->set_method(checked.estimator.method == EstimationMethod::kCls ? v1::ESTIMATION_METHOD_CLS
                                                                   : v1::ESTIMATION_METHOD_MLE);
  e->set_estimate_time_offset(checked.estimator.estimate_time_offset);
  e->set_estimate_clock_drift(checked.estimator.estimate_clock_drift);
  e->set_time_offset_s(checked.alignment.time_offset_s);
  e->set_max_gap_s(checked.alignment.max_gap_s);
  e->set_outlier_sigma(checked.estimator.outlier_sigma.value_or(-1));  // the proto's "off" is negative
  e->set_time_offset_search_s(checked.time_offset_search_s == 0 ? -1 : checked.time_offset_search_s);
  e->set_ins_error_model(FormatInsErrorModel(checked.estimator.ins_error_model));
  if (!checked.ins_spec.empty()) *c.mutable_ins_spec() = InsSpecToProto(checked.ins_spec);
  if (!checked.conventions.IsDefault()) *c.mutable_input_conventions() = InputConventionsToProto(checked.conventions);
  if (checked.aberration.any()) c.set_aberration(FormatAberrationTerms(checked.aberration));
  v1::VerdictThresholds* t = c.mutable_verdict_thresholds();
  t->set_max_chi2_per_dof(checked.thresholds.max_chi2_per_dof);
  t->set_max_outlier_fraction(checked.thresholds.max_outlier_fraction);
  t->set_max_misalignment_deg(checked.thresholds.max_misalignment_deg);
  t->set_max_eop_days_outside(checked.thresholds.max_eop_days_outside);
  t->set_max_time_offset_sigma_s(checked.thresholds.max_time_offset_sigma_s);
  t->set_min_epochs(static_cast<uint32_t>(std::min<int64_t>(checked.thresholds.min_epochs, UINT32_MAX)));
  return c;
}

absl::StatusOr<QuaternionNormRule> QuaternionNormRuleFromFlags() {
  const double tolerance = absl::GetFlag(FLAGS_quaternion_norm_tolerance);
  if (tolerance == 0) return QuaternionNormRule{};
  if (!(tolerance > 0 && tolerance <= 0.01)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--quaternion-norm-tolerance = %g; must be in (0, 0.01], or 0 for the rule by decimals", tolerance));
  }
  return QuaternionNormRule{.fixed_tolerance = tolerance};
}

}  // namespace starref
