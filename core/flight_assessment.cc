#include "core/flight_assessment.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/clock_drift.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {

absl::Status ValidateAssessmentOptions(const AssessmentOptions& o) {
  const AlignmentOptions& a = o.alignment;
  const EstimatorOptions& e = o.estimator;
  RETURN_IF_ERROR(e.noise.Validate());
  // Up to 100 s: the whole leap-second offsets between time scales (69.184 s, TT − UTC) fit in.
  if (!std::isfinite(a.time_offset_s) || std::abs(a.time_offset_s) > 100) {
    return absl::InvalidArgumentError(
        absl::StrFormat("time_offset_s = %g; must be finite and within ±100 s", a.time_offset_s));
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
  if (e.estimate_clock_drift && !e.estimate_time_offset) {
    return absl::InvalidArgumentError(
        "estimate_clock_drift needs estimate_time_offset (the drift is of the offset): give --estimate-time-offset too");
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

AberrationTerms AberrationOf(const AssessmentOptions& options, const PassChanges& changes) {
  const bool toggle = changes.hypothesis && changes.hypothesis->toggle_aberration;
  return toggle ? ToggledAberration(options.aberration) : options.aberration;
}

bool Inside(const RejectedSegment& s, TaiTime t) { return t.ns > s.start.ns && t.ns <= s.end.ns; }

bool IsInsCause(DiagnosisCause c) { return c == DiagnosisCause::kFrozenIns; }

}  // namespace

FlightAssessment::FlightAssessment(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                   double pairing_time_offset_s, Warnings* warnings, bool track_rates,
                                   PassChanges changes)
    : options_(options),
      aligner_(PairingAt(options.alignment, pairing_time_offset_s)),
      converter_(options.frame_model, AberrationOf(options, changes)),
      eop_(eop),
      estimator_(PairedAt(options.estimator, pairing_time_offset_s)),
      pairing_time_offset_s_(pairing_time_offset_s),
      noise_(options.estimator.noise),
      warnings_(warnings),
      changes_(std::move(changes)) {
  if (!changes_.hypothesis) changes_.hypothesis = InputHypothesis{.conventions = options.conventions};
  const InputHypothesis& h = *changes_.hypothesis;
  reread_ = !changes_.excluded.empty() || h.swap_lat_lon || !(h.conventions == options.conventions);
  if (track_rates) {
    if (options.time_offset_search_s > 0) rate_track_.emplace();
    keeper_.emplace(options.time_scale, options.ins_time_scale.value_or(options.time_scale), pairing_time_offset_s,
                    options.alignment.max_gap_s);
    frozen_ihdst_.emplace();
    frozen_ins_.emplace();
  }
}

DiagnosisSamples FlightAssessment::TakeDiagnosisSamples() {
  DiagnosisSamples out;
  if (keeper_) {
    keeper_->Finish();
    out.kept = std::move(keeper_);
    keeper_.reset();
  }
  for (auto* finder : {&frozen_ins_, &frozen_ihdst_}) {
    if (!*finder) continue;
    (*finder)->Finish();
    for (RejectedSegment s : (*finder)->runs()) {
      s.cause = finder == &frozen_ins_ ? DiagnosisCause::kFrozenIns : DiagnosisCause::kFrozenTracker;
      out.frozen.push_back(s);
    }
  }
  return out;
}

absl::Status FlightAssessment::AddIhdst(const IhdstSample& sample) { return AddIhdst(std::span(&sample, 1)); }

absl::Status FlightAssessment::AddIns(const InsSample& sample) { return AddIns(std::span(&sample, 1)); }

absl::Status FlightAssessment::AddIhdst(std::span<const IhdstSample> given) {
  std::span<const IhdstSample> samples = given;
  if (reread_) {
    ihdst_changed_.clear();
    for (const IhdstSample& s : given) {
      IhdstSample r = ReadAgain(*changes_.hypothesis, options_.conventions, s);
      for (RejectedSegment& seg : changes_.excluded) {
        if (!Inside(seg, s.t)) continue;
        if (s.valid) ++seg.epochs;
        if (!IsInsCause(seg.cause)) r.valid = false;
      }
      ihdst_changed_.push_back(r);
    }
    samples = ihdst_changed_;
  }
  if (frozen_ihdst_) {
    for (const IhdstSample& s : samples) {
      const Eigen::Quaterniond& q = s.q_is;
      frozen_ihdst_->Add(s.t, {q.w(), q.x(), q.y(), q.z(), 0, 0, 0});
    }
  }
  if (keeper_) {
    for (const IhdstSample& s : samples) keeper_->AddIhdst(s);
  }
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

absl::Status FlightAssessment::AddIns(std::span<const InsSample> given) {
  std::span<const InsSample> samples = given;
  if (reread_) {
    ins_changed_.clear();
    const bool euler = options_.ins_euler.value_or(true);
    for (const InsSample& s : given) {
      bool left_out = false;
      for (const RejectedSegment& seg : changes_.excluded) left_out |= IsInsCause(seg.cause) && Inside(seg, s.t);
      if (left_out) continue;
      ins_changed_.push_back(ReadAgain(*changes_.hypothesis, options_.conventions, euler, s));
    }
    samples = ins_changed_;
  }
  if (frozen_ins_) {
    for (const InsSample& s : samples) {
      const Eigen::Quaterniond& q = s.q_ng;
      frozen_ins_->Add(s.t, {q.w(), q.x(), q.y(), q.z(), s.position.lat_rad, s.position.lon_rad, s.position.alt_m});
    }
  }
  if (keeper_) {
    for (const InsSample& s : samples) keeper_->AddIns(s);
  }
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

VerdictReport FlightAssessment::Judge(const Estimate& estimate, const std::optional<ClockOffsetFound>& clock_search,
                                      bool cause_diagnosed) const {
  const EpochLog& epochs = estimator_.epochs();
  VerdictInputs in{.estimate = &estimate,
                   .paired = static_cast<int64_t>(epochs.size()),
                   .estimate_time_offset = options_.estimator.estimate_time_offset,
                   .time_offset_search_s = options_.time_offset_search_s,
                   .outlier_sigma = options_.estimator.outlier_sigma,
                   .clock_search = clock_search,
                   .time_scale = options_.time_scale,
                   .eop = &eop_,
                   .cause_diagnosed = cause_diagnosed};
  if (!epochs.empty()) {
    in.first_epoch = TaiTime{epochs[0].t_ns};
    in.last_epoch = TaiTime{epochs[epochs.size() - 1].t_ns};
  }
  return JudgeAssessment(in, options_.thresholds);
}

namespace {

// The passes of one reading of a flight (see AssessFlight): the last pass and its estimate.
struct Passes {
  std::unique_ptr<FlightAssessment> pass;
  Estimate estimate;
  std::optional<ClockDriftFit> drift;  // κ in drift (the pairing's plus the last fit's correction)
  std::optional<ClockOffsetFound> clock_search;  // the first reading's first pass only
  DiagnosisSamples diagnosis;                     // likewise
};

absl::StatusOr<Passes> RunPasses(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                 const FlightFeed& feed, const PassChanges& changes, bool first_reading,
                                 Warnings* warnings) {
  Passes out;
  double pairing_offset = options.alignment.time_offset_s - (changes.hypothesis ? changes.hypothesis->ins_shift_s : 0);
  AssessmentOptions one_shot = options;
  one_shot.estimator.refine_running = false;  // one Solve() at the end
  const bool drift = options.estimator.estimate_clock_drift;
  for (int solves = 0, passes = 0; solves < (drift ? 8 : 3); ++passes) {
    *warnings = Warnings();
    const bool first = first_reading && passes == 0;
    out.pass = std::make_unique<FlightAssessment>(one_shot, eop, pairing_offset, warnings, first, changes);
    RETURN_IF_ERROR(feed(*out.pass));
    RETURN_IF_ERROR(out.pass->Finish());
    if (first) {
      out.diagnosis = out.pass->TakeDiagnosisSamples();
      if (out.pass->rate_track()) {
        out.clock_search = out.pass->rate_track()->Search(options.time_offset_search_s);
        // Far from where the epochs were paired: paired again there before the refinement, whose
        // linearisation holds for milliseconds only.
        if (const std::optional<ClockOffsetFound> usable = UsableClockSearch(out.clock_search);
            options.estimator.estimate_time_offset && usable &&
            std::abs(usable->tau_s - pairing_offset) > kRepairAfterSearchS) {
          pairing_offset = usable->tau_s;
          continue;
        }
      }
    }
    ASSIGN_OR_RETURN(out.estimate, out.pass->estimator().Solve());
    ++solves;
    if (drift) {
      // The offset along the flight, from its middle: paired again along the line until it settles.
      const EpochLog& log = out.pass->estimator().epochs();
      if (one_shot.alignment.drift_reference_ns == 0 && !log.empty()) {
        one_shot.alignment.drift_reference_ns = log[0].t_ns / 2 + log[log.size() - 1].t_ns / 2;
      }
      const double dtau = out.estimate.time_offset_s - pairing_offset;
      std::optional<ClockDriftFit> fit = FitClockDrift(log, out.pass->estimator().outlier_flags(), out.estimate, dtau,
                                                       options.estimator.noise, one_shot.alignment.drift_reference_ns);
      if (!fit) break;
      const double half_span_s = log.empty() ? 0 : static_cast<double>(log[log.size() - 1].t_ns - log[0].t_ns) * 0.5e-9;
      const bool settled = std::abs(fit->drift) * half_span_s <= 20e-6 && std::abs(fit->offset_at_reference_s) <= 20e-6;
      fit->drift += one_shot.alignment.clock_drift;
      out.drift = fit;
      if (settled) break;
      one_shot.alignment.clock_drift = fit->drift;
      pairing_offset += fit->offset_at_reference_s;
      continue;
    }
    if (!options.estimator.estimate_time_offset || std::abs(out.estimate.time_offset_s - pairing_offset) <= 20e-6) {
      break;
    }
    pairing_offset = out.estimate.time_offset_s;
  }
  return out;
}

double MisalignmentDeg(const Estimate& e) { return AngleBetween(e.q_nnp, Eigen::Quaterniond::Identity()) * kRadToDeg; }

bool Misfits(const Estimate& e, int64_t paired, const VerdictThresholds& t) {
  return FitsBadly(e, paired, t) || MisalignmentDeg(e) > t.max_misalignment_deg;
}

// The trials of the diagnosis, the promising ones proven over the whole flight (diagnosis.h).
std::vector<Diagnosis> Diagnose(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                const FlightFeed& feed, const PassChanges& kept_changes,
                                const DiagnosisSampleKeeper& kept, const Estimate& as_read) {
  std::vector<Diagnosis> out;
  const VerdictThresholds& thr = options.thresholds;
  const std::vector<Trial> trials = RunTrials(kept, {.frame_model = options.frame_model,
                                                     .aberration = options.aberration,
                                                     .conventions = options.conventions,
                                                     .ins_euler = options.ins_euler,
                                                     .noise = options.estimator.noise,
                                                     .eop = &eop});
  if (trials.empty()) return out;
  const Trial& base = trials[0];
  const bool y_fails = MisalignmentDeg(as_read) > thr.max_misalignment_deg;
  int proven = 0;
  for (size_t i = 1; i < trials.size(); ++i) {
    const Trial& t = trials[i];
    const bool promising =
        std::isfinite(t.chi2_per_dof) && t.outlier_fraction < 0.5 &&
        (t.chi2_per_dof < base.chi2_per_dof / 10 ||
         (y_fails && t.misalignment_deg <= thr.max_misalignment_deg && t.chi2_per_dof <= 1.5 * base.chi2_per_dof));
    if (!promising) continue;
    Diagnosis d{.cause = t.cause, .chi2_per_dof = t.chi2_per_dof, .hypothesis = t.hypothesis};
    if (proven < 2) {
      ++proven;
      PassChanges changes = kept_changes;
      changes.hypothesis = t.hypothesis;
      Warnings unused;
      const absl::StatusOr<Passes> run = RunPasses(options, eop, feed, changes, false, &unused);
      if (run.ok()) {
        const Estimate& e = run->estimate;
        const int64_t paired = static_cast<int64_t>(run->pass->estimator().epochs().size());
        d.whole_flight = true;
        d.chi2_per_dof = e.ChiSquarePerDof();
        d.explains = !Misfits(e, paired, thr);
        d.description = absl::StrFormat("%s: the whole flight then fits with chi2/dof %.3g and |Y| = %.3g°%s",
                                        t.description, d.chi2_per_dof, MisalignmentDeg(e),
                                        d.explains ? "" : ", still failing the checks");
        if (d.explains) d.fix = t.fix;
      }
    }
    if (!d.whole_flight) {
      d.description = absl::StrFormat("%s: chi2/dof %.3g on a subsample of %d epochs (as read: %.3g)",
                                      t.description, t.chi2_per_dof, t.epochs, base.chi2_per_dof);
    }
    out.push_back(std::move(d));
    if (out.back().explains || out.size() >= 4) break;
  }
  // A drifting INS clock: the offset and its drift estimated (several passes, so only when no
  // reading explains the data).
  if ((out.empty() || !out.front().explains) && !options.estimator.estimate_clock_drift &&
      options.estimator.method == EstimationMethod::kMle) {
    AssessmentOptions changed = options;
    changed.estimator.estimate_time_offset = changed.estimator.estimate_clock_drift = true;
    Warnings unused;
    if (const absl::StatusOr<Passes> run = RunPasses(changed, eop, feed, kept_changes, false, &unused);
        run.ok() && run->drift) {
      const Estimate& e = run->estimate;
      const int64_t paired = static_cast<int64_t>(run->pass->estimator().epochs().size());
      const double ppm = run->drift->drift * 1e6, sigma_ppm = run->drift->drift_sigma * 1e6;
      if (std::abs(ppm) > 3 * sigma_ppm) {
        Diagnosis d{.cause = DiagnosisCause::kClockDrift, .chi2_per_dof = e.ChiSquarePerDof(), .whole_flight = true};
        d.explains = !Misfits(e, paired, thr);
        d.description = absl::StrFormat(
            "the INS clock runs %s by %.1f ppm (±%.1f), %.3f s at the middle of the flight: with the offset and its "
            "drift estimated the whole flight fits with chi2/dof %.3g%s",
            ppm < 0 ? "fast" : "slow", std::abs(ppm), sigma_ppm, e.time_offset_s, d.chi2_per_dof,
            d.explains ? "" : ", still failing the checks");
        if (d.explains) d.fix = "--estimate-time-offset --estimate-clock-drift";
        out.insert(out.begin(), std::move(d));
      }
    }
  }
  // The noise model: a correlated INS error declared white, or noise above the declared (the INS's
  // at its fitted white level, or the tracker's scaled by the misfit; the better fit is named).
  if (out.empty() || !out.front().explains) {
    struct NoiseTrial {
      AssessmentOptions options;
      std::string fix, what;
    };
    std::vector<NoiseTrial> noise_trials;
    const InsErrorModel& model = options.estimator.ins_error_model;
    if (model.kind == InsErrorModelKind::kNone) {
      NoiseTrial t{options, "--ins-error-model auto", "the INS's error is slow (correlated), not white"};
      t.options.estimator.ins_error_model = InsErrorModel::Auto();
      noise_trials.push_back(std::move(t));
    }
    // Rounded up to two significant digits.
    const auto up = [](double v) {
      const double step = std::pow(10.0, std::floor(std::log10(v)) - 1);
      return std::ceil(v / step - 1e-9) * step;
    };
    if (as_read.ins_error) {
      const Eigen::Vector3d fitted = as_read.ins_error->white_euler_rad;
      const Eigen::Vector3d declared = options.estimator.noise.ins_euler_rad;
      if ((fitted.array() > 1.5 * declared.array()).any()) {
        NoiseTrial t{options, "", ""};
        std::vector<std::string> deg;
        for (int a = 0; a < 3; ++a) {
          t.options.estimator.noise.ins_euler_rad[a] = up(std::max(fitted[a], declared[a]) * kRadToDeg) * kDegToRad;
          deg.push_back(absl::StrFormat("%.2g", t.options.estimator.noise.ins_euler_rad[a] * kRadToDeg));
        }
        t.fix = absl::StrCat("--ins-noise-deg ", absl::StrJoin(deg, ","));
        t.what = absl::StrFormat("the INS's white noise is %.2g times the declared",
                                 (fitted.array() / declared.array()).maxCoeff());
        noise_trials.push_back(std::move(t));
      }
    }
    if (const double chi2 = as_read.ChiSquarePerDof(); chi2 > thr.max_chi2_per_dof && std::isfinite(chi2)) {
      NoiseTrial t{options, "", ""};
      NoiseModel& n = t.options.estimator.noise;
      const double k = std::sqrt(chi2);
      n.ihdst_cross_rad = up(n.ihdst_cross_rad * k * kRadToArcsec) * kArcsecToRad;
      n.ihdst_about_rad = up(n.ihdst_about_rad * k * kRadToArcsec) * kArcsecToRad;
      t.fix = absl::StrFormat("--ihdst-noise-arcsec %.2g,%.2g", n.ihdst_cross_rad * kRadToArcsec,
                              n.ihdst_about_rad * kRadToArcsec);
      t.what = absl::StrFormat("the tracker's noise is %.2g times the declared", k);
      noise_trials.push_back(std::move(t));
    }
    std::optional<Diagnosis> best;
    for (const NoiseTrial& t : noise_trials) {
      Warnings unused;
      const absl::StatusOr<Passes> run = RunPasses(t.options, eop, feed, kept_changes, false, &unused);
      if (!run.ok()) continue;
      const Estimate& e = run->estimate;
      const int64_t paired = static_cast<int64_t>(run->pass->estimator().epochs().size());
      Diagnosis d{.cause = DiagnosisCause::kInsNoise, .chi2_per_dof = e.ChiSquarePerDof(), .whole_flight = true};
      d.explains = !Misfits(e, paired, thr);
      d.description = absl::StrFormat(
          "%s: with %s the whole flight fits with chi2/dof %.3g and %.1f%% outliers%s", t.what, t.fix, d.chi2_per_dof,
          100.0 * static_cast<double>(e.outliers) / static_cast<double>(std::max<int64_t>(1, paired)),
          d.explains ? "" : ", still failing the checks");
      if (d.explains) d.fix = t.fix;
      // The one that explains, and of those the fit nearest 1.
      const auto score = [](const Diagnosis& x) { return std::abs(std::log(std::max(x.chi2_per_dof, 1e-9))); };
      if (!best || (d.explains && !best->explains) || (d.explains == best->explains && score(d) < score(*best))) {
        best = std::move(d);
      }
    }
    if (best) out.insert(out.begin(), std::move(*best));
  }
  if (out.empty() || !out.front().explains) {
    std::vector<std::string> tried;
    for (size_t i = 1; i < trials.size(); ++i) tried.push_back(std::string(DiagnosisCauseName(trials[i].cause)));
    std::sort(tried.begin(), tried.end());
    tried.erase(std::unique(tried.begin(), tried.end()), tried.end());
    const Trial* best = trials.size() > 1 ? &trials[1] : nullptr;
    Diagnosis none{.cause = DiagnosisCause::kUnexplained, .chi2_per_dof = base.chi2_per_dof};
    none.description = absl::StrFormat(
        "none of the usual mistakes explains the misfit: tried %s on a subsample of %d epochs%s", absl::StrJoin(tried, ", "),
        base.epochs,
        best ? absl::StrFormat("; the best, %s, gives chi2/dof %.3g against %.3g as read", best->description,
                               best->chi2_per_dof, base.chi2_per_dof)
             : std::string());
    out.push_back(std::move(none));
  }
  std::stable_sort(out.begin(), out.end(), [](const Diagnosis& a, const Diagnosis& b) { return a.explains > b.explains; });
  return out;
}

std::string SegmentNote(const RejectedSegment& s, TaiTime flight_start, TaiTime flight_end) {
  const double span_s = static_cast<double>(s.end.ns - s.start.ns) * 1e-9;
  const double flight_s = std::max(1e-9, static_cast<double>(flight_end.ns - flight_start.ns) * 1e-9);
  return absl::StrFormat(
      "the %s repeated its last sample from %s to %s (%.1f s, %.1f%% of the flight, %d samples): a frozen logger; "
      "the %d tracker epochs in it are left out of the estimate and do not count as outliers",
      s.cause == DiagnosisCause::kFrozenIns ? "INS" : "tracker", FormatIsoUtc(s.start), FormatIsoUtc(s.end), span_s,
      100 * span_s / flight_s, s.samples, s.epochs);
}

}  // namespace

absl::StatusOr<AssessmentResult> AssessFlight(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                              const FlightFeed& feed,
                                              const std::function<void(const EpochError&)>& on_epoch) {
  RETURN_IF_ERROR(ValidateAssessmentOptions(options));
  Warnings warnings;  // the last pass's: every pass meets the same samples
  AssessmentOptions one_shot = options;
  one_shot.estimator.refine_running = false;
  ASSIGN_OR_RETURN(Passes run, RunPasses(options, eop, feed, {}, true, &warnings));
  std::optional<ClockOffsetFound> clock_search = run.clock_search;
  DiagnosisSamples samples = std::move(run.diagnosis);
  // A frozen stream's spans are left out, and the flight read again without them.
  PassChanges kept_changes;
  if (!samples.frozen.empty()) {
    kept_changes.excluded = samples.frozen;
    ASSIGN_OR_RETURN(run, RunPasses(options, eop, feed, kept_changes, false, &warnings));
  }
  Estimate estimate = run.estimate;
  FlightAssessment* pass = run.pass.get();
  DecouplingEstimator& estimator = pass->estimator();
  const int64_t paired = static_cast<int64_t>(estimator.epochs().size());
  // Not estimated, fitting badly, and the rates show an offset: what estimating it from there gives
  // names it precisely (a pass of its own; the result is this one's).
  if (const std::optional<ClockOffsetFound> usable = UsableClockSearch(clock_search);
      !options.estimator.estimate_time_offset && options.estimator.method == EstimationMethod::kMle && usable &&
      std::abs(usable->tau_s - options.alignment.time_offset_s) >= kClockOffsetWorthNamingS &&
      FitsBadly(estimate, paired, options.thresholds)) {
    AssessmentOptions probe = one_shot;
    probe.estimator.estimate_time_offset = true;
    Warnings unused;
    FlightAssessment at_found(probe, eop, usable->tau_s, &unused, false, kept_changes);
    if (feed(at_found).ok() && at_found.Finish().ok()) {
      if (const absl::StatusOr<Estimate> e = at_found.estimator().Solve(); e.ok()) {
        clock_search->refined_tau_s = e->time_offset_s;
        clock_search->refined_chi2_per_dof = e->ChiSquarePerDof();
        clock_search->refined_passes =
            !Misfits(*e, static_cast<int64_t>(at_found.estimator().epochs().size()), options.thresholds);
      }
    }
  }
  std::vector<Diagnosis> diagnoses;
  if (samples.kept && options.estimator.method == EstimationMethod::kMle &&
      Misfits(estimate, paired, options.thresholds)) {
    diagnoses = Diagnose(options, eop, feed, kept_changes, *samples.kept, estimate);
    // The clock offset the rates show, when estimating it from there fits.
    if (clock_search && clock_search->refined_chi2_per_dof && clock_search->refined_passes) {
      Diagnosis d{.cause = DiagnosisCause::kClockOffset,
                  .chi2_per_dof = *clock_search->refined_chi2_per_dof,
                  .whole_flight = true,
                  .fix = "--estimate-time-offset",
                  .explains = true};
      d.description = absl::StrFormat("the INS clock is %.4f s %s the tracker's: estimated from there, the whole "
                                      "flight fits with chi2/dof %.3g",
                                      std::abs(*clock_search->refined_tau_s),
                                      *clock_search->refined_tau_s > 0 ? "behind" : "ahead of",
                                      d.chi2_per_dof);
      diagnoses.insert(diagnoses.begin(), std::move(d));
      std::erase_if(diagnoses, [](const Diagnosis& x) { return x.cause == DiagnosisCause::kUnexplained; });
      std::stable_sort(diagnoses.begin(), diagnoses.end(),
                       [](const Diagnosis& a, const Diagnosis& b) { return a.explains > b.explains; });
    }
  }
  AssessmentResult result;
  result.estimate = estimate;
  result.frame_model = options.frame_model;
  result.paired = paired;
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
  // A reading that explains the data comes first; the clock hint, if it is not that, would mislead.
  const bool explained = !diagnoses.empty() && diagnoses.front().explains;
  const bool clock_explains = explained && diagnoses.front().cause == DiagnosisCause::kClockOffset;
  result.verdict = pass->Judge(estimate, explained && !clock_explains ? std::nullopt : clock_search, explained);
  if (explained && !clock_explains) {
    const Diagnosis& d = diagnoses.front();
    result.verdict.reasons.insert(result.verdict.reasons.begin(),
                                  absl::StrFormat("%s: rerun with %s", d.description, d.fix));
  } else if (!diagnoses.empty() && !explained) {
    result.verdict.reasons.push_back(diagnoses.back().description);
  }
  result.rejected_segments = pass->excluded();
  // Runs of outliers as segments too: a misfit that lives in one part of the flight.
  {
    const EpochLog& log = estimator.epochs();
    const std::vector<bool>& flags = estimator.outlier_flags();
    for (size_t i = 0; i < log.size();) {
      if (!flags[i]) {
        ++i;
        continue;
      }
      size_t j = i;
      while (j + 1 < log.size() && flags[j + 1]) ++j;
      const int64_t n = static_cast<int64_t>(j - i + 1);
      if (n >= FrozenRunFinder::kMinRunSamples && log[j].t_ns - log[i].t_ns >= FrozenRunFinder::kMinRunNs) {
        result.rejected_segments.push_back({.start = TaiTime{log[i].t_ns}, .end = TaiTime{log[j].t_ns}, .samples = n,
                                            .epochs = n, .cause = DiagnosisCause::kOutlierRun});
      }
      i = j + 1;
    }
  }
  if (result.first_epoch) {
    int64_t in_runs = 0, runs = 0;
    std::vector<std::string> spans;
    const double flight_s =
        std::max(1e-9, static_cast<double>(result.last_epoch->ns - result.first_epoch->ns) * 1e-9);
    for (const RejectedSegment& s : result.rejected_segments) {
      if (s.cause != DiagnosisCause::kOutlierRun) {
        result.verdict.notes.push_back(SegmentNote(s, *result.first_epoch, *result.last_epoch));
        continue;
      }
      in_runs += s.epochs;
      ++runs;
      const double span_s = static_cast<double>(s.end.ns - s.start.ns) * 1e-9;
      if (spans.size() < 3) {
        spans.push_back(absl::StrFormat("%s to %s (%.1f s, %.1f%% of the flight)", FormatIsoUtc(s.start),
                                        FormatIsoUtc(s.end), span_s, 100 * span_s / flight_s));
      }
    }
    // Where the misfit lives: most outliers in a few runs is one part of the flight gone wrong,
    // not noise; the rest is judged by its own fit.
    if (estimate.outliers > 0 && 2 * in_runs >= estimate.outliers) {
      result.verdict.reasons.push_back(absl::StrFormat(
          "where: %d of the %d outliers lie in %d run%s of consecutive epochs, %s%s: one part of the flight does "
          "not fit (a tracker holding a wrong attitude, an INS off for a while), and is left out; the rest fits "
          "with chi2/dof %.3g",
          in_runs, estimate.outliers, runs, runs > 1 ? "s" : "", absl::StrJoin(spans, ", "),
          runs > static_cast<int64_t>(spans.size()) ? " …" : "",
          estimate.ChiSquarePerDof()));
    }
  }
  result.diagnoses = std::move(diagnoses);
  if (run.drift) {
    result.clock_drift = run.drift->drift;
    result.clock_drift_sigma = run.drift->drift_sigma;
  }
  result.conventions = options.conventions;
  result.aberration = options.aberration;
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
