#include "proto/translation.h"

#include <cmath>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/observability_advice.h"
#include "core/rotation.h"
#include "core/samples.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "google/protobuf/util/json_util.h"
#include "proto/api_limits.h"

namespace starref {
namespace {

// RunningEstimate and AssessmentSummary carry the same three fields.
template <class Message>
void SetWeakestDirection(const Estimate& e, Message* out) {
  if (e.GeometryCovariance().rows() < 6) return;  // no covariance yet (a running estimate before its first)
  const WeakestDirection weakest = DescribeWeakestDirection(e.GeometryCovariance().block<6, 6>(0, 0), e.observability);
  out->set_weakest_direction(weakest.name);
  out->set_weakest_direction_sigma_deg(weakest.sigma_rad * kRadToDeg);
  out->set_observability_advice(weakest.advice);
}

// Prefixes an error from a sample's check with the sample's place, built only on failure.
absl::Status AtSample(absl::string_view field, int i, const absl::Status& s) {
  if (s.ok()) return s;
  return absl::Status(
      s.code(), absl::StrFormat("%s[%d]%s%s", field, i, absl::StartsWith(s.message(), ".") ? "" : ".", s.message()));
}

absl::Status SizeMismatch(absl::string_view field, absl::string_view column, int got, int want) {
  return absl::InvalidArgumentError(
      absl::StrFormat("%s.%s has %d values; %s.time_ns has %d: every column must have one value per sample", field,
                      column, got, field, want));
}

}  // namespace

absl::StatusOr<TimeScale> TimeScaleFromProto(int value, absl::string_view field) {
  switch (value) {
    case v1::TIME_SCALE_UNSPECIFIED:
    case v1::TIME_SCALE_GPS: return TimeScale::kGps;
    case v1::TIME_SCALE_TAI: return TimeScale::kTai;
    case v1::TIME_SCALE_UTC: return TimeScale::kUtc;
    case v1::TIME_SCALE_TT: return TimeScale::kTt;
  }
  return absl::InvalidArgumentError(absl::StrFormat("%s = %d; not a TimeScale value", field, value));
}

v1::TimeScale TimeScaleToProto(TimeScale scale) {
  switch (scale) {
    case TimeScale::kGps: return v1::TIME_SCALE_GPS;
    case TimeScale::kTai: return v1::TIME_SCALE_TAI;
    case TimeScale::kUtc: return v1::TIME_SCALE_UTC;
    case TimeScale::kTt: return v1::TIME_SCALE_TT;
  }
  return v1::TIME_SCALE_UNSPECIFIED;
}

absl::StatusOr<FrameModel> FrameModelFromProto(int value, absl::string_view field) {
  switch (value) {
    case v1::FRAME_MODEL_UNSPECIFIED:
    case v1::FRAME_MODEL_IAU2006: return FrameModel::kIau2006;
    case v1::FRAME_MODEL_PAPER: return FrameModel::kPaper;
  }
  return absl::InvalidArgumentError(absl::StrFormat("%s = %d; not a FrameModel value", field, value));
}

v1::FrameModel FrameModelToProto(FrameModel model) {
  return model == FrameModel::kPaper ? v1::FRAME_MODEL_PAPER : v1::FRAME_MODEL_IAU2006;
}

v1::Observability ObservabilityToProto(Observability o) {
  switch (o) {
    case Observability::kOk: return v1::OBSERVABILITY_OK;
    case Observability::kWeak: return v1::OBSERVABILITY_WEAK;
    case Observability::kNotObservable: return v1::OBSERVABILITY_NOT_OBSERVABLE;
  }
  return v1::OBSERVABILITY_UNSPECIFIED;
}

absl::StatusOr<AssessmentOptions> AssessmentOptionsFromProto(const v1::SessionConfig& c) {
  AssessmentOptions o;
  ASSIGN_OR_RETURN(o.frame_model, FrameModelFromProto(c.frame_model(), "config.frame_model"));
  const v1::NoiseModel& n = c.noise();
  const NoiseModel d = NoiseModel::Default();
  const auto pick = [](double given, double scale, double fallback) { return given == 0 ? fallback : given * scale; };
  NoiseModel& noise = o.estimator.noise;
  noise.ihdst_cross_rad = pick(n.ihdst_cross_arcsec(), kArcsecToRad, d.ihdst_cross_rad);
  noise.ihdst_about_rad = pick(n.ihdst_about_arcsec(), kArcsecToRad, d.ihdst_about_rad);
  noise.ins_euler_rad = {pick(n.ins_roll_deg(), kDegToRad, d.ins_euler_rad[0]),
                         pick(n.ins_pitch_deg(), kDegToRad, d.ins_euler_rad[1]),
                         pick(n.ins_yaw_deg(), kDegToRad, d.ins_euler_rad[2])};
  const v1::EstimatorOptions& e = c.estimator();
  switch (e.method()) {
    case v1::ESTIMATION_METHOD_UNSPECIFIED:
    case v1::ESTIMATION_METHOD_MLE: o.estimator.method = EstimationMethod::kMle; break;
    case v1::ESTIMATION_METHOD_CLS: o.estimator.method = EstimationMethod::kCls; break;
    default:
      return absl::InvalidArgumentError(
          absl::StrFormat("config.estimator.method = %d; not an EstimationMethod value", e.method()));
  }
  o.estimator.estimate_time_offset = e.estimate_time_offset();
  o.estimator.estimate_clock_drift = e.estimate_clock_drift();
  o.alignment.time_offset_s = e.time_offset_s();
  o.alignment.max_gap_s = e.max_gap_s() == 0 ? AlignmentOptions().max_gap_s : e.max_gap_s();
  // The proto's shipped meaning: 0 is the default, a negative value turns the rejection off.
  if (e.outlier_sigma() < 0) {
    o.estimator.outlier_sigma = std::nullopt;
  } else if (e.outlier_sigma() > 0) {
    o.estimator.outlier_sigma = e.outlier_sigma();
  }
  o.time_offset_search_s =
      e.time_offset_search_s() == 0 ? 1 : (e.time_offset_search_s() < 0 ? 0 : e.time_offset_search_s());
  {
    absl::StatusOr<InsErrorModel> model = ParseInsErrorModel(e.ins_error_model());
    if (!model.ok()) return absl::InvalidArgumentError(absl::StrCat("config.estimator.ins_error_model: ", model.status().message()));
    o.estimator.ins_error_model = *model;
  }
  ASSIGN_OR_RETURN(o.conventions, InputConventionsFromProto(c.input_conventions()));
  if (!c.aberration().empty()) {
    absl::StatusOr<AberrationTerms> terms = ParseAberrationTerms(c.aberration());
    if (!terms.ok()) return absl::InvalidArgumentError(absl::StrCat("config.aberration: ", terms.status().message()));
    if (terms->vehicle) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "config.aberration = \"%s\"; the vehicle term needs a velocity, which INS samples do not carry: "
          "give none, annual, diurnal or annual,diurnal",
          c.aberration()));
    }
    o.aberration = *terms;
  }
  if (c.has_ins_spec()) {
    const v1::InsSpecification& spec = c.ins_spec();
    if (!std::isfinite(spec.heading_deg()) || !std::isfinite(spec.tilt_deg()) || spec.heading_deg() < 0 ||
        spec.tilt_deg() < 0 || spec.heading_deg() > 10 || spec.tilt_deg() > 10) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "config.ins_spec: heading_deg = %g, tilt_deg = %g; each must be in [0, 10] degrees (0: not specified)",
          spec.heading_deg(), spec.tilt_deg()));
    }
    if (spec.level() != v1::INS_SPEC_LEVEL_UNSPECIFIED && spec.level() != v1::INS_SPEC_LEVEL_ONE_SIGMA &&
        spec.level() != v1::INS_SPEC_LEVEL_P95) {
      return absl::InvalidArgumentError(
          absl::StrFormat("config.ins_spec.level = %d; not an InsSpecLevel value", spec.level()));
    }
    o.ins_spec = {.heading_rad = spec.heading_deg() * kDegToRad,
                  .tilt_rad = spec.tilt_deg() * kDegToRad,
                  .percent95 = spec.level() == v1::INS_SPEC_LEVEL_P95};
  }
  const v1::VerdictThresholds& t = c.verdict_thresholds();
  const VerdictThresholds dt;
  o.thresholds = {.max_chi2_per_dof = pick(t.max_chi2_per_dof(), 1, dt.max_chi2_per_dof),
                  .max_outlier_fraction = pick(t.max_outlier_fraction(), 1, dt.max_outlier_fraction),
                  .max_misalignment_deg = pick(t.max_misalignment_deg(), 1, dt.max_misalignment_deg),
                  .max_eop_days_outside = pick(t.max_eop_days_outside(), 1, dt.max_eop_days_outside),
                  .max_time_offset_sigma_s = pick(t.max_time_offset_sigma_s(), 1, dt.max_time_offset_sigma_s),
                  .min_epochs = t.min_epochs() == 0 ? dt.min_epochs : static_cast<int64_t>(t.min_epochs())};
  ASSIGN_OR_RETURN(o.time_scale, TimeScaleFromProto(c.time_scale(), "config.time_scale"));
  absl::Status valid = ValidateAssessmentOptions(o);
  if (!valid.ok()) return absl::InvalidArgumentError(absl::StrCat("config: ", valid.message()));
  return o;
}

absl::StatusOr<SessionEarthOrientation> EarthOrientationFromProto(const v1::EarthOrientationConfig& c,
                                                                  const EopTable* server_table,
                                                                  absl::string_view field) {
  SessionEarthOrientation eo;
  eo.server_table = server_table;
  eo.outside = c.error_outside_table() ? EopOutsidePolicy::kError : EopOutsidePolicy::kNearestWithWarning;
  if (c.has_dut1_s()) eo.constants.ut1_minus_utc_s = c.dut1_s();
  if (c.has_xp_arcsec()) eo.constants.xp_arcsec = c.xp_arcsec();
  if (c.has_yp_arcsec()) eo.constants.yp_arcsec = c.yp_arcsec();
  for (const auto& [value, name] : {std::pair{eo.constants.ut1_minus_utc_s, "dut1_s"},
                                    {eo.constants.xp_arcsec, "xp_arcsec"},
                                    {eo.constants.yp_arcsec, "yp_arcsec"}}) {
    if (value) RETURN_IF_ERROR(CheckFinite(*value, absl::StrFormat("%s.%s", field, name)));
  }
  if (c.rows_size() > 0) {
    std::vector<EopRow> rows;
    for (const v1::EopRow& r : c.rows()) {
      rows.push_back({r.mjd(), r.ut1_minus_utc_s(), r.xp_arcsec(), r.yp_arcsec(), r.predicted()});
    }
    ASSIGN_OR_RETURN(eo.own_table, EopTable::FromRows(std::move(rows), absl::StrCat(field, ".rows")));
  }
  return eo;
}

void EarthOrientationToProto(const std::vector<EopRow>& rows, const EopConstants& constants,
                             v1::EarthOrientationConfig* out) {
  for (const EopRow& r : rows) {
    v1::EopRow* p = out->add_rows();
    p->set_mjd(r.mjd);
    p->set_ut1_minus_utc_s(r.ut1_minus_utc_s);
    p->set_xp_arcsec(r.xp_arcsec);
    p->set_yp_arcsec(r.yp_arcsec);
    p->set_predicted(r.predicted);
  }
  if (constants.ut1_minus_utc_s) out->set_dut1_s(*constants.ut1_minus_utc_s);
  if (constants.xp_arcsec) out->set_xp_arcsec(*constants.xp_arcsec);
  if (constants.yp_arcsec) out->set_yp_arcsec(*constants.yp_arcsec);
}

absl::StatusOr<std::vector<IhdstSample>> IhdstFromProto(const v1::IhdstColumns& c, TimeScale scale,
                                                        absl::string_view field, Warnings* warnings) {
  const int n = c.time_ns_size();
  for (const auto& [size, name] : {std::pair{c.q_is_w_size(), "q_is_w"},
                                   {c.q_is_x_size(), "q_is_x"},
                                   {c.q_is_y_size(), "q_is_y"},
                                   {c.q_is_z_size(), "q_is_z"}}) {
    if (size != n) return SizeMismatch(field, name, size, n);
  }
  if (c.valid_size() != 0 && c.valid_size() != n) return SizeMismatch(field, "valid", c.valid_size(), n);
  std::vector<IhdstSample> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    absl::StatusOr<TaiTime> t = ToTai(scale, c.time_ns(i), warnings);
    if (!t.ok()) {
      return AtSample(
          field, i,
          absl::InvalidArgumentError(absl::StrFormat("time_ns = %d: %s", c.time_ns(i), t.status().message())));
    }
    absl::StatusOr<IhdstSample> s = IhdstSampleFromValues(*t, {c.q_is_w(i), c.q_is_x(i), c.q_is_y(i), c.q_is_z(i)},
                                                          c.valid_size() == 0 || c.valid(i));
    RETURN_IF_ERROR(AtSample(field, i, s.status()));
    out.push_back(*s);
  }
  return out;
}

absl::StatusOr<std::vector<InsSample>> InsFromProto(const v1::InsColumns& c, TimeScale scale, absl::string_view field,
                                                    Warnings* warnings) {
  const int n = c.time_ns_size();
  for (const auto& [size, name] :
       {std::pair{c.lat_deg_size(), "lat_deg"}, {c.lon_deg_size(), "lon_deg"}, {c.alt_m_size(), "alt_m"}}) {
    if (size != n) return SizeMismatch(field, name, size, n);
  }
  const bool euler = c.roll_deg_size() > 0 || c.pitch_deg_size() > 0 || c.yaw_deg_size() > 0;
  const bool quaternion = c.q_ng_w_size() > 0 || c.q_ng_x_size() > 0 || c.q_ng_y_size() > 0 || c.q_ng_z_size() > 0;
  if (n > 0 && euler == quaternion) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: give the attitude as either roll_deg, pitch_deg, yaw_deg or q_ng_w..q_ng_z, not %s", field,
                        euler ? "both" : "neither"));
  }
  if (euler) {
    for (const auto& [size, name] :
         {std::pair{c.roll_deg_size(), "roll_deg"}, {c.pitch_deg_size(), "pitch_deg"}, {c.yaw_deg_size(), "yaw_deg"}}) {
      if (size != n) return SizeMismatch(field, name, size, n);
    }
  } else {
    for (const auto& [size, name] : {std::pair{c.q_ng_w_size(), "q_ng_w"},
                                     {c.q_ng_x_size(), "q_ng_x"},
                                     {c.q_ng_y_size(), "q_ng_y"},
                                     {c.q_ng_z_size(), "q_ng_z"}}) {
      if (size != n) return SizeMismatch(field, name, size, n);
    }
  }
  std::vector<InsSample> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    InsValues v;
    absl::StatusOr<TaiTime> t = ToTai(scale, c.time_ns(i), warnings);
    if (!t.ok()) {
      return AtSample(
          field, i,
          absl::InvalidArgumentError(absl::StrFormat("time_ns = %d: %s", c.time_ns(i), t.status().message())));
    }
    v.t = *t;
    v.lat_deg = c.lat_deg(i);
    v.lon_deg = c.lon_deg(i);
    v.alt_m = c.alt_m(i);
    v.euler = euler;
    v.attitude = euler ? std::array<double, 4>{c.roll_deg(i), c.pitch_deg(i), c.yaw_deg(i), 0}
                       : std::array<double, 4>{c.q_ng_w(i), c.q_ng_x(i), c.q_ng_y(i), c.q_ng_z(i)};
    absl::StatusOr<InsSample> s = InsSampleFromValues(v);
    RETURN_IF_ERROR(AtSample(field, i, s.status()));
    out.push_back(*s);
  }
  return out;
}

absl::Status IhdstToProto(const IhdstSample& s, TimeScale scale, v1::IhdstColumns* out) {
  ASSIGN_OR_RETURN(const int64_t ns, FromTai(scale, s.t, nullptr));
  out->add_time_ns(ns);
  out->add_q_is_w(s.q_is.w());
  out->add_q_is_x(s.q_is.x());
  out->add_q_is_y(s.q_is.y());
  out->add_q_is_z(s.q_is.z());
  if (!s.valid || out->valid_size() > 0) {
    while (out->valid_size() < out->time_ns_size() - 1) out->add_valid(true);
    out->add_valid(s.valid);
  }
  return absl::OkStatus();
}

absl::Status InsToProto(const InsSample& s, TimeScale scale, v1::InsColumns* out) {
  ASSIGN_OR_RETURN(const int64_t ns, FromTai(scale, s.t, nullptr));
  out->add_time_ns(ns);
  out->add_lat_deg(s.position.lat_rad * kRadToDeg);
  out->add_lon_deg(s.position.lon_rad * kRadToDeg);
  out->add_alt_m(s.position.alt_m);
  out->add_q_ng_w(s.q_ng.w());
  out->add_q_ng_x(s.q_ng.x());
  out->add_q_ng_y(s.q_ng.y());
  out->add_q_ng_z(s.q_ng.z());
  return absl::OkStatus();
}

v1::EulerAnglesDeg AnglesToProto(double roll, double pitch, double yaw) {
  v1::EulerAnglesDeg a;
  a.set_roll(roll * kRadToDeg);
  a.set_pitch(pitch * kRadToDeg);
  a.set_yaw(yaw * kRadToDeg);
  return a;
}

v1::AttitudeErrorStatistics StatisticsToProto(const AttitudeErrorStatistics& s) {
  const auto axis = [](const AxisStatistics& a) {
    v1::AxisStatistics p;
    p.set_count(static_cast<uint32_t>(a.count));
    p.set_mean(a.mean * kRadToDeg);
    p.set_std(a.std * kRadToDeg);
    p.set_rms(a.rms * kRadToDeg);
    p.set_max_abs(a.max_abs * kRadToDeg);
    if (a.p50_abs) p.set_p50_abs(*a.p50_abs * kRadToDeg);
    if (a.p95_abs) p.set_p95_abs(*a.p95_abs * kRadToDeg);
    if (a.p99_abs) p.set_p99_abs(*a.p99_abs * kRadToDeg);
    return p;
  };
  v1::AttitudeErrorStatistics p;
  *p.mutable_roll() = axis(s.roll);
  *p.mutable_pitch() = axis(s.pitch);
  *p.mutable_yaw() = axis(s.yaw);
  return p;
}

v1::AssessmentSummary SummaryToProto(const AssessmentResult& r) {
  v1::AssessmentSummary s;
  s.mutable_epochs()->set_paired(static_cast<uint32_t>(r.paired));
  s.mutable_epochs()->set_unpaired(static_cast<uint32_t>(r.unpaired));
  s.mutable_epochs()->set_outliers(static_cast<uint32_t>(r.outliers));
  const Estimate& e = r.estimate;
  const EulerZyx x = EulerFromQuaternion(e.q_sg), y = EulerFromQuaternion(e.q_nnp);
  *s.mutable_installation_error_deg() = AnglesToProto(x.roll, x.pitch, x.yaw);
  *s.mutable_installation_error_sigma_deg() =
      AnglesToProto(e.x_euler_sigma_rad[0], e.x_euler_sigma_rad[1], e.x_euler_sigma_rad[2]);
  *s.mutable_misalignment_error_deg() = AnglesToProto(y.roll, y.pitch, y.yaw);
  *s.mutable_misalignment_error_sigma_deg() =
      AnglesToProto(e.y_euler_sigma_rad[0], e.y_euler_sigma_rad[1], e.y_euler_sigma_rad[2]);
  s.set_time_offset_s(e.time_offset_s);
  s.set_time_offset_sigma_s(e.time_offset_sigma_s);
  s.set_observability(ObservabilityToProto(e.observability));
  SetWeakestDirection(e, &s);
  *s.mutable_ame_before_deg() = StatisticsToProto(r.before);
  *s.mutable_ame_after_deg() = StatisticsToProto(r.after);
  s.set_frame_model(FrameModelToProto(r.frame_model));
  AddWarnings(r.warnings.list(), s.mutable_warnings());
  s.set_verdict(VerdictToProto(r.verdict.verdict));
  AddWarnings(r.verdict.reasons, s.mutable_verdict_reasons());
  if (e.dof >= 0) {
    s.set_fit_chi2_per_dof(e.ChiSquarePerDof());
    s.set_fit_dof(static_cast<uint32_t>(e.dof));
  }
  if (const std::optional<double> k = r.verdict.sigma_scale) {
    *s.mutable_installation_error_sigma_scaled_deg() =
        AnglesToProto(*k * e.x_euler_sigma_rad[0], *k * e.x_euler_sigma_rad[1], *k * e.x_euler_sigma_rad[2]);
    *s.mutable_misalignment_error_sigma_scaled_deg() =
        AnglesToProto(*k * e.y_euler_sigma_rad[0], *k * e.y_euler_sigma_rad[1], *k * e.y_euler_sigma_rad[2]);
    if (e.time_offset_estimated) s.set_time_offset_sigma_scaled_s(*k * e.time_offset_sigma_s);
  }
  s.set_time_scale(TimeScaleToProto(r.time_scale));
  if (r.first_epoch) s.set_first_epoch_utc(FormatIsoUtc(*r.first_epoch));
  if (r.last_epoch) s.set_last_epoch_utc(FormatIsoUtc(*r.last_epoch));
  *s.mutable_ins_error() = InsErrorReportToProto(r);
  for (const Diagnosis& d : r.diagnoses) {
    v1::Diagnosis* p = s.add_diagnoses();
    p->set_cause(DiagnosisCauseToProto(d.cause));
    p->set_description(d.description);
    if (std::isfinite(d.chi2_per_dof)) p->set_chi2_per_dof(d.chi2_per_dof);
    p->set_whole_flight(d.whole_flight);
    p->set_fix(d.fix);
    p->set_explains(d.explains);
  }
  for (const RejectedSegment& g : r.rejected_segments) {
    v1::RejectedSegment* p = s.add_rejected_segments();
    p->set_start_utc(FormatIsoUtc(g.start));
    p->set_end_utc(FormatIsoUtc(g.end));
    p->set_cause(DiagnosisCauseToProto(g.cause));
    p->set_samples(static_cast<uint32_t>(g.samples));
    p->set_epochs(static_cast<uint32_t>(g.epochs));
  }
  if (!r.conventions.IsDefault()) *s.mutable_input_conventions() = InputConventionsToProto(r.conventions);
  s.set_aberration(FormatAberrationTerms(r.aberration));
  if (r.clock_drift) {
    s.set_clock_drift_ppm(*r.clock_drift * 1e6);
    s.set_clock_drift_sigma_ppm(*r.clock_drift_sigma * 1e6);
  }
  return s;
}

v1::DiagnosisCause DiagnosisCauseToProto(DiagnosisCause cause) {
  // The proto's values are the core's in order, from 1.
  return static_cast<v1::DiagnosisCause>(static_cast<int>(cause) + 1);
}

v1::InsSpecification InsSpecToProto(const InsSpec& spec) {
  v1::InsSpecification out;
  out.set_heading_deg(spec.heading_rad * kRadToDeg);
  out.set_tilt_deg(spec.tilt_rad * kRadToDeg);
  out.set_level(spec.percent95 ? v1::INS_SPEC_LEVEL_P95 : v1::INS_SPEC_LEVEL_ONE_SIGMA);
  return out;
}

v1::InsErrorReport InsErrorReportToProto(const AssessmentResult& r) {
  v1::InsErrorReport out;
  const Estimate& e = r.estimate;
  const std::optional<InsErrorFit>& fit = e.ins_error;
  out.set_model_requested(fit ? FormatInsErrorModel(fit->requested) : "none");
  out.set_model_used(fit ? FormatInsErrorModel(fit->used) : "none");
  if (fit) {
    *out.mutable_white_noise_deg() =
        AnglesToProto(fit->white_euler_rad[0], fit->white_euler_rad[1], fit->white_euler_rad[2]);
    if (fit->fast_dof > 0) out.set_fast_chi2_per_dof(fit->fast_chi2 / static_cast<double>(fit->fast_dof));
    if (fit->slow_dof > 0) out.set_slow_chi2_per_dof(fit->slow_chi2 / static_cast<double>(fit->slow_dof));
    out.set_block_s(fit->block_s);
  }
  const char* names[3] = {"tilt_north", "tilt_east", "heading"};
  for (int a = 0; a < 3; ++a) {
    v1::InsErrorAxis* axis = out.add_navigation_axes();
    axis->set_axis(names[a]);
    axis->set_std_deg(r.ins_error.navigation_std_rad[a] * kRadToDeg);
    if (!fit || !fit->used.HasProcess()) continue;
    const auto set = [](double rad, double scale, auto setter) {
      if (std::isfinite(rad)) setter(rad * scale);
    };
    const AxisFit& af = fit->axes[a];
    const bool fitted = fit->requested.kind == InsErrorModelKind::kAuto;
    axis->set_slow_error_found(fitted ? af.significant : fit->used.gm_sigma_rad[a] > 0);
    if (fit->used.gm_sigma_rad[a] > 0) {
      axis->set_gm_sigma_deg(fit->used.gm_sigma_rad[a] * kRadToDeg);
      axis->set_gm_tau_s(fit->used.gm_tau_s[a]);
      if (fitted) {
        set(af.gm_sigma_sigma_rad, kRadToDeg, [&](double v) { axis->set_gm_sigma_sigma_deg(v); });
        set(af.gm_tau_sigma_s, 1, [&](double v) { axis->set_gm_tau_sigma_s(v); });
      }
    }
    if (a < 2 && fit->used.schuler_amplitude_rad[a] > 0) {
      axis->set_schuler_amplitude_deg(fit->used.schuler_amplitude_rad[a] * kRadToDeg);
      if (fitted) {
        set(af.schuler_amplitude_sigma_rad, kRadToDeg, [&](double v) { axis->set_schuler_amplitude_sigma_deg(v); });
      }
    }
  }
  const AllanDeviation& allan = r.ins_error.allan;
  v1::AllanDeviation* ad = out.mutable_allan_deviation();
  for (size_t k = 0; k < allan.tau_s.size(); ++k) {
    ad->add_tau_s(allan.tau_s[k]);
    ad->add_roll_arcsec(allan.euler_rad[0][k] * kRadToArcsec);
    ad->add_pitch_arcsec(allan.euler_rad[1][k] * kRadToArcsec);
    ad->add_yaw_arcsec(allan.euler_rad[2][k] * kRadToArcsec);
  }
  if (!r.ins_error.spec_given.empty()) *out.mutable_spec() = InsSpecToProto(r.ins_error.spec_given);
  for (const InsSpecResult& sr : r.ins_error.spec) {
    v1::InsSpecResult* p = out.add_spec_results();
    p->set_axis(sr.axis);
    p->set_limit_deg(sr.limit_rad * kRadToDeg);
    p->set_measured_deg(sr.measured_rad * kRadToDeg);
    p->set_pass(sr.pass);
    p->set_confidence(sr.confidence);
    p->set_effective_samples(sr.effective_samples);
  }
  return out;
}

v1::Verdict VerdictToProto(Verdict v) {
  switch (v) {
    case Verdict::kOk: return v1::VERDICT_OK;
    case Verdict::kSuspect: return v1::VERDICT_SUSPECT;
    case Verdict::kNotObservable: return v1::VERDICT_NOT_OBSERVABLE;
  }
  return v1::VERDICT_UNSPECIFIED;
}

void VerdictToProto(const VerdictReport& report, const Estimate& e, v1::RunningEstimate* out) {
  out->set_verdict(VerdictToProto(report.verdict));
  AddWarnings(report.reasons, out->mutable_verdict_reasons());
  if (e.dof > 0) out->set_fit_chi2_per_dof(e.ChiSquarePerDof());
}

void AddWarnings(const std::vector<std::string>& warnings, google::protobuf::RepeatedPtrField<std::string>* out) {
  for (size_t i = 0; i < warnings.size() && i < kMaxWarningsListed; ++i) out->Add(std::string(warnings[i]));
  if (warnings.size() > kMaxWarningsListed) {
    out->Add(absl::StrFormat("%d more warnings not listed (only the first %d are)",
                             warnings.size() - kMaxWarningsListed, kMaxWarningsListed));
  }
}

void EstimateToProto(const Estimate& e, v1::RunningEstimate* out) {
  const EulerZyx x = EulerFromQuaternion(e.q_sg), y = EulerFromQuaternion(e.q_nnp);
  *out->mutable_installation_error_deg() = AnglesToProto(x.roll, x.pitch, x.yaw);
  *out->mutable_installation_error_sigma_deg() =
      AnglesToProto(e.x_euler_sigma_rad[0], e.x_euler_sigma_rad[1], e.x_euler_sigma_rad[2]);
  *out->mutable_misalignment_error_deg() = AnglesToProto(y.roll, y.pitch, y.yaw);
  *out->mutable_misalignment_error_sigma_deg() =
      AnglesToProto(e.y_euler_sigma_rad[0], e.y_euler_sigma_rad[1], e.y_euler_sigma_rad[2]);
  out->set_time_offset_s(e.time_offset_s);
  out->set_observability(ObservabilityToProto(e.observability));
  SetWeakestDirection(e, out);
  out->set_ins_error_model(e.ins_error ? FormatInsErrorModel(e.ins_error->used) : "none");
}

void AppendAttitudeError(const EpochError& e, TimeScale scale, v1::AttitudeErrorColumns* out) {
  absl::StatusOr<int64_t> ns = FromTai(scale, TaiTime{e.t_ns}, nullptr);
  out->add_time_ns(ns.ok() ? *ns : e.t_ns);
  out->add_before_roll_deg(e.before.roll * kRadToDeg);
  out->add_before_pitch_deg(e.before.pitch * kRadToDeg);
  out->add_before_yaw_deg(e.before.yaw * kRadToDeg);
  out->add_after_roll_deg(e.after.roll * kRadToDeg);
  out->add_after_pitch_deg(e.after.pitch * kRadToDeg);
  out->add_after_yaw_deg(e.after.yaw * kRadToDeg);
  out->add_before_rx_deg(e.rotation_before.x() * kRadToDeg);
  out->add_before_ry_deg(e.rotation_before.y() * kRadToDeg);
  out->add_before_rz_deg(e.rotation_before.z() * kRadToDeg);
  out->add_after_rx_deg(e.rotation_after.x() * kRadToDeg);
  out->add_after_ry_deg(e.rotation_after.y() * kRadToDeg);
  out->add_after_rz_deg(e.rotation_after.z() * kRadToDeg);
  out->add_outlier(e.outlier);
}

std::string MessageJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  options.add_whitespace = false;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(message, &out, options);
  return status.ok() ? out : std::string("{}");
}

std::string SummaryJson(const v1::AssessmentSummary& summary) { return MessageJson(summary); }

absl::Status ParseMessageJson(absl::string_view json, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(json.data(), json.size()), message, options);
  if (status.ok()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("the body is not a %s in proto3 JSON: %s", message->GetDescriptor()->name(), status.ToString()));
}

namespace {

// The proto's fields beside the command-line names SetInputConvention takes.
struct ConventionField {
  const char* option;
  const std::string& (v1::InputConventions::*get)() const;
  void (v1::InputConventions::*set)(const std::string&);
  bool InputConventions::*flag;
  const char* other_value;
};
const ConventionField kConventionFields[] = {
    {"ihdst-quaternion-frame", &v1::InputConventions::ihdst_quaternion_frame,
     &v1::InputConventions::set_ihdst_quaternion_frame, &InputConventions::ihdst_inverse, "q_si"},
    {"ihdst-quaternion-order", &v1::InputConventions::ihdst_quaternion_order,
     &v1::InputConventions::set_ihdst_quaternion_order, &InputConventions::ihdst_scalar_last, "xyzw"},
    {"ins-quaternion-frame", &v1::InputConventions::ins_quaternion_frame,
     &v1::InputConventions::set_ins_quaternion_frame, &InputConventions::ins_inverse, "q_gn"},
    {"ins-quaternion-order", &v1::InputConventions::ins_quaternion_order,
     &v1::InputConventions::set_ins_quaternion_order, &InputConventions::ins_scalar_last, "xyzw"},
    {"ins-heading", &v1::InputConventions::ins_heading, &v1::InputConventions::set_ins_heading,
     &InputConventions::ins_heading_enu, "enu"},
    {"ins-angle-unit", &v1::InputConventions::ins_angle_unit, &v1::InputConventions::set_ins_angle_unit,
     &InputConventions::ins_radians, "rad"},
    {"ins-frame", &v1::InputConventions::ins_frame, &v1::InputConventions::set_ins_frame,
     &InputConventions::ins_frame_enu, "enu"},
};

}  // namespace

v1::InputConventions InputConventionsToProto(const InputConventions& c) {
  v1::InputConventions p;
  for (const ConventionField& f : kConventionFields) {
    if (c.*f.flag) (p.*f.set)(f.other_value);
  }
  return p;
}

absl::StatusOr<InputConventions> InputConventionsFromProto(const v1::InputConventions& p) {
  InputConventions c;
  for (const ConventionField& f : kConventionFields) {
    const std::string& value = (p.*f.get)();
    if (value.empty()) continue;
    if (absl::Status s = SetInputConvention(f.option, value, &c); !s.ok()) {
      std::string field(f.option);
      for (char& ch : field) ch = ch == '-' ? '_' : ch;
      return absl::InvalidArgumentError(absl::StrCat("config.input_conventions.", field, ": ", s.message()));
    }
  }
  if (absl::Status s = ValidateInputConventions(c); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("config.input_conventions: ", s.message()));
  }
  return c;
}

}  // namespace starref
