#include "core/flight_assessment.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {

absl::Status ValidateAssessmentOptions(const AssessmentOptions& o) {
  const AlignmentOptions& a = o.alignment;
  const EstimatorOptions& e = o.estimator;
  RETURN_IF_ERROR(e.noise.Validate());
  if (!std::isfinite(a.time_offset_s) || std::abs(a.time_offset_s) > 10) {
    return absl::InvalidArgumentError(
        absl::StrFormat("time_offset_s = %g; must be finite and within ±10 s", a.time_offset_s));
  }
  if (!std::isfinite(a.max_gap_s) || a.max_gap_s <= 0 || a.max_gap_s > 10) {
    return absl::InvalidArgumentError(absl::StrFormat("max_gap_s = %g; must be within (0, 10] s", a.max_gap_s));
  }
  if (e.outlier_sigma && !(*e.outlier_sigma >= 2 && std::isfinite(*e.outlier_sigma))) {
    return absl::InvalidArgumentError(
        absl::StrFormat("outlier_sigma = %g; must be at least 2 (or off: 0 on the command line, negative in the API)",
                        *e.outlier_sigma));
  }
  if (e.estimate_time_offset && e.method != EstimationMethod::kMle) {
    return absl::InvalidArgumentError("estimate_time_offset needs method mle, not cls");
  }
  if (e.ins_error_model.kind == InsErrorModelKind::kFixed && e.method != EstimationMethod::kMle) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "ins_error_model = \"%s\" needs method mle: cls, the paper's method, takes the INS noise as white "
        "(use --ins-error-model none or auto with cls)",
        FormatInsErrorModel(e.ins_error_model)));
  }
  if (!std::isfinite(o.time_offset_search_s) || o.time_offset_search_s < 0 || o.time_offset_search_s > 10) {
    return absl::InvalidArgumentError(
        absl::StrFormat("time_offset_search_s = %g; must be within [0, 10] s (0: no search)", o.time_offset_search_s));
  }
  RETURN_IF_ERROR(ValidateVerdictThresholds(o.thresholds));
  if (o.aberration.vehicle) {
    return absl::InvalidArgumentError(
        "aberration term vehicle is not available when assessing (no velocity in the INS data)");
  }
  return absl::OkStatus();
}

namespace {

AlignmentOptions PairingAt(AlignmentOptions options, double time_offset_s) {
  options.time_offset_s = time_offset_s;
  return options;
}

EstimatorOptions PairedAt(EstimatorOptions options, double pairing_time_offset_s) {
  options.pairing_time_offset_s = pairing_time_offset_s;
  return options;
}

}  // namespace

FlightAssessment::FlightAssessment(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                   double pairing_time_offset_s, Warnings* warnings, bool track_rates)
    : options_(options),
      aligner_(PairingAt(options.alignment, pairing_time_offset_s)),
      converter_(options.frame_model, options.aberration),
      eop_(eop),
      estimator_(PairedAt(options.estimator, pairing_time_offset_s)),
      pairing_time_offset_s_(pairing_time_offset_s),
      noise_(options.estimator.noise),
      warnings_(warnings) {
  if (track_rates) rate_track_.emplace();
}

absl::Status FlightAssessment::AddIhdst(const IhdstSample& sample) { return AddIhdst(std::span(&sample, 1)); }

absl::Status FlightAssessment::AddIns(const InsSample& sample) { return AddIns(std::span(&sample, 1)); }

absl::Status FlightAssessment::AddIhdst(std::span<const IhdstSample> samples) {
  RETURN_IF_ERROR(aligner_.AddIhdst(samples));
  if (samples.empty()) return absl::OkStatus();
  if (rate_track_) {
    for (const IhdstSample& s : samples) {
      if (s.valid) rate_track_->AddIhdst(s.t, s.q_is);
    }
  }
  if (!ihdst_first_) ihdst_first_ = samples.front().t;
  ihdst_last_ = samples.back().t;
  return Drain();
}

absl::Status FlightAssessment::AddIns(std::span<const InsSample> samples) {
  RETURN_IF_ERROR(aligner_.AddIns(samples));
  if (samples.empty()) return absl::OkStatus();
  if (rate_track_) {
    for (const InsSample& s : samples) rate_track_->AddIns(s.t, s.q_ng);
  }
  if (!ins_first_) ins_first_ = samples.front().t;
  ins_last_ = samples.back().t;
  return Drain();
}

absl::Status FlightAssessment::Drain() {
  std::vector<PairedEpoch> paired = aligner_.TakePaired();
  if (paired.empty()) return absl::OkStatus();
  batch_.clear();
  for (const PairedEpoch& p : paired) {
    ASSIGN_OR_RETURN(const EarthOrientation eo, eop_.At(p.t, warnings_));
    const Eigen::Quaterniond q_ns =
        converter_.Qns(p.t, p.position, eo, p.q_is, Eigen::Vector3d::Zero(), nullptr, warnings_);
    batch_.push_back(MakeEstimationEpoch(p.t.ns, q_ns, p.q_ng, p.rate_g, noise_, p.ins_fraction));
  }
  estimator_.AddEpochs(batch_);
  return absl::OkStatus();
}

absl::Status FlightAssessment::Finish() {
  aligner_.Finish();
  RETURN_IF_ERROR(Drain());
  if (estimator_.epochs().empty()) {
    const auto span = [](const std::optional<TaiTime>& a, const std::optional<TaiTime>& b) {
      return a ? absl::StrFormat("%s to %s", FormatIsoUtc(*a), FormatIsoUtc(*b)) : std::string("no samples");
    };
    return absl::FailedPreconditionError(
        absl::StrFormat("no IHDST epoch could be paired with INS samples on both sides within the maximum gap: "
                        "IHDST %s, INS %s (time offset %.6f s)",
                        span(ihdst_first_, ihdst_last_), span(ins_first_, ins_last_), pairing_time_offset_s_));
  }
  return absl::OkStatus();
}

VerdictReport FlightAssessment::Judge(const Estimate& estimate,
                                      const std::optional<ClockOffsetFound>& clock_search) const {
  const EpochLog& epochs = estimator_.epochs();
  VerdictInputs in{.estimate = &estimate,
                   .paired = static_cast<int64_t>(epochs.size()),
                   .estimate_time_offset = options_.estimator.estimate_time_offset,
                   .time_offset_search_s = options_.time_offset_search_s,
                   .outlier_sigma = options_.estimator.outlier_sigma,
                   .clock_search = clock_search,
                   .time_scale = options_.time_scale,
                   .eop = &eop_};
  if (!epochs.empty()) {
    in.first_epoch = TaiTime{epochs[0].t_ns};
    in.last_epoch = TaiTime{epochs[epochs.size() - 1].t_ns};
  }
  return JudgeAssessment(in, options_.thresholds);
}

absl::StatusOr<AssessmentResult> AssessFlight(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                              const FlightFeed& feed,
                                              const std::function<void(const EpochError&)>& on_epoch) {
  RETURN_IF_ERROR(ValidateAssessmentOptions(options));
  Warnings warnings;  // the last pass's: every pass meets the same samples
  double pairing_offset = options.alignment.time_offset_s;
  std::optional<FlightAssessment> pass;
  Estimate estimate;
  AssessmentOptions one_shot = options;
  one_shot.estimator.refine_running = false;  // one Solve() at the end
  std::optional<ClockOffsetFound> clock_search;
  for (int solves = 0, passes = 0; solves < 3; ++passes) {
    warnings = Warnings();
    const bool first = passes == 0;
    pass.emplace(one_shot, eop, pairing_offset, &warnings, first && options.time_offset_search_s > 0);
    RETURN_IF_ERROR(feed(*pass));
    RETURN_IF_ERROR(pass->Finish());
    if (first && pass->rate_track()) {
      clock_search = pass->rate_track()->Search(options.time_offset_search_s);
      // Far from where the epochs were paired: paired again there before the refinement, whose
      // linearisation holds for milliseconds only.
      if (const std::optional<ClockOffsetFound> usable = UsableClockSearch(clock_search);
          options.estimator.estimate_time_offset && usable &&
          std::abs(usable->tau_s - pairing_offset) > kRepairAfterSearchS) {
        pairing_offset = usable->tau_s;
        continue;
      }
    }
    ASSIGN_OR_RETURN(estimate, pass->estimator().Solve());
    ++solves;
    if (!options.estimator.estimate_time_offset || std::abs(estimate.time_offset_s - pairing_offset) <= 20e-6) break;
    pairing_offset = estimate.time_offset_s;
  }
  DecouplingEstimator& estimator = pass->estimator();
  // Not estimated, fitting badly, and the rates show an offset: what estimating it from there gives
  // names it precisely (a pass of its own; the result is this one's).
  if (const std::optional<ClockOffsetFound> usable = UsableClockSearch(clock_search);
      !options.estimator.estimate_time_offset && options.estimator.method == EstimationMethod::kMle && usable &&
      std::abs(usable->tau_s - options.alignment.time_offset_s) >= kClockOffsetWorthNamingS &&
      FitsBadly(estimate, static_cast<int64_t>(estimator.epochs().size()), options.thresholds)) {
    AssessmentOptions probe = one_shot;
    probe.estimator.estimate_time_offset = true;
    Warnings unused;
    FlightAssessment at_found(probe, eop, usable->tau_s, &unused);
    if (feed(at_found).ok() && at_found.Finish().ok()) {
      if (const absl::StatusOr<Estimate> e = at_found.estimator().Solve(); e.ok()) {
        clock_search->refined_tau_s = e->time_offset_s;
        clock_search->refined_chi2_per_dof = e->ChiSquarePerDof();
      }
    }
  }
  AssessmentResult result;
  result.estimate = estimate;
  result.frame_model = options.frame_model;
  result.paired = static_cast<int64_t>(estimator.epochs().size());
  result.unpaired = pass->unpaired();
  result.outliers = estimate.outliers;
  AttitudeErrorAccumulator before, after;
  before.Reserve(estimator.epochs().size());
  after.Reserve(estimator.epochs().size());
  const bool judge_spec = !options.ins_spec.empty();
  // The navigation-frame spread (Welford), of C(A X̂)·Log((A X̂)ᵀ Ŷ B): the INS's slow error ψ.
  Eigen::Vector3d nav_mean = Eigen::Vector3d::Zero(), nav_m2 = Eigen::Vector3d::Zero();
  int64_t nav_n = 0;
  std::optional<int64_t> first_used_ns, last_used_ns;
  const double dtau = estimate.time_offset_s - pass->pairing_time_offset_s();
  for (size_t i = 0; i < estimator.epochs().size(); ++i) {
    const EstimationEpoch& ep = estimator.epochs()[i];
    const Eigen::Quaterniond q_npg = dtau == 0 ? ep.q_npg : ep.q_npg * ExpSo3(-ep.rate_g.cast<double>() * dtau);
    EpochError e = ComputeEpochError(ep.t_ns, ep.q_ns, q_npg, estimate.q_sg, estimate.q_nnp);
    e.outlier = estimator.outlier_flags()[i];
    if (!e.outlier) {
      before.Add(e.before);
      after.Add(e.after);
      const Eigen::Vector3d nav = e.q_ng_reference * e.rotation_after;
      ++nav_n;
      const Eigen::Vector3d d = nav - nav_mean;
      nav_mean += d / static_cast<double>(nav_n);
      nav_m2 += d.cwiseProduct(nav - nav_mean);
      if (!first_used_ns) first_used_ns = ep.t_ns;
      last_used_ns = ep.t_ns;
    }
    if (on_epoch) on_epoch(e);
  }
  result.before = before.Summarize();
  result.after = after.Summarize();
  if (nav_n > 1) result.ins_error.navigation_std_rad = (nav_m2 / static_cast<double>(nav_n - 1)).cwiseSqrt();
  const double step_s = nav_n > 1 ? static_cast<double>(*last_used_ns - *first_used_ns) * 1e-9 /
                                        static_cast<double>(nav_n - 1)
                                  : 0;
  if (nav_n > 1) {
    std::vector<int> m;
    for (int a = 0; a < 3; ++a) result.ins_error.allan.euler_rad[a] = OverlappingAllanDeviation(after.values(a), &m);
    for (int k : m) result.ins_error.allan.tau_s.push_back(k * step_s);
  }
  result.ins_error.spec_given = options.ins_spec;
  if (judge_spec && nav_n > 1) {
    const InsSpec& spec = options.ins_spec;
    const char* names[3] = {"roll", "pitch", "yaw"};
    for (int a = 0; a < 3; ++a) {
      const double limit = a < 2 ? spec.tilt_rad : spec.heading_rad;
      if (limit > 0) {
        result.ins_error.spec.push_back(JudgeInsSpecAxis(names[a], after.values(a), step_s, limit, spec.percent95));
      }
    }
  }
  result.clock_search = clock_search;
  result.time_scale = options.time_scale;
  if (!estimator.epochs().empty()) {
    result.first_epoch = TaiTime{estimator.epochs()[0].t_ns};
    result.last_epoch = TaiTime{estimator.epochs()[estimator.epochs().size() - 1].t_ns};
  }
  result.verdict = pass->Judge(estimate, clock_search);
  for (const std::string& note : result.verdict.notes) warnings.Add(note);
  if (pass->unpaired() > 0) {
    warnings.Add(
        absl::StrFormat("%d IHDST epochs were not paired (no INS sample within %.3f s on "
                        "both sides, or marked invalid)",
                        pass->unpaired(), options.alignment.max_gap_s));
  }
  result.warnings = std::move(warnings);
  return result;
}

}  // namespace starref
