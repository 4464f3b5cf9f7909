#include "core/verdict.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

constexpr double kDayS = 86400;

// Past the years ERFA's leap-second table knows: a date that is most likely misread. (Running
// estimates are judged at every batch: no formatting here.)
bool PastLeapSecondTable(TaiTime t) {
  static const TaiTime start = [] {
    absl::StatusOr<TaiTime> s = ParseIsoUtc(absl::StrFormat("%04d-01-01T00:00:00Z", FirstDubiousYear()), nullptr);
    return s.ok() ? *s : TaiTime{std::numeric_limits<int64_t>::max()};
  }();
  return t >= start;
}

std::string DateOf(TaiTime t) { return FormatIsoUtc(t).substr(0, 10); }

std::string Upper(TimeScale s) {
  std::string name(TimeScaleName(s));
  for (char& c : name) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return name;
}

// The table's first and last row as instants.
std::optional<std::pair<TaiTime, TaiTime>> TableSpan(const EopTable* table) {
  if (table == nullptr || table->rows().empty()) return std::nullopt;
  absl::StatusOr<TaiTime> first = TaiFromUtc({.mjd = table->rows().front().mjd}, nullptr);
  absl::StatusOr<TaiTime> last = TaiFromUtc({.mjd = table->rows().back().mjd}, nullptr);
  if (!first.ok() || !last.ok()) return std::nullopt;
  return std::make_pair(*first, *last);
}

// How far [first, last] reaches outside the table, days (0 inside).
double DaysOutside(TaiTime first, TaiTime last, const std::pair<TaiTime, TaiTime>& table) {
  return std::max({0.0, table.first.SecondsSince(first) / kDayS, last.SecondsSince(table.second) / kDayS});
}

// When the flight's dates are implausible as read (far outside the Earth orientation table, or
// past the years ERFA's leap-second table knows) but plausible in another time scale: which.
std::string TimeScaleHint(const VerdictInputs& in) {
  if (!in.first_epoch || !in.last_epoch) return "";
  const TaiTime first = *in.first_epoch;
  absl::StatusOr<int64_t> raw = FromTai(in.time_scale, first, nullptr);
  if (!raw.ok()) return "";
  const std::optional<std::pair<TaiTime, TaiTime>> table = TableSpan(in.eop ? in.eop->table() : nullptr);
  const bool implausible = table ? DaysOutside(first, *in.last_epoch, *table) > 30 : PastLeapSecondTable(first);
  if (!implausible) return "";
  for (TimeScale other : {TimeScale::kUtc, TimeScale::kGps, TimeScale::kTai, TimeScale::kTt}) {
    if (other == in.time_scale) continue;
    absl::StatusOr<TaiTime> alt = ToTai(other, *raw, nullptr);
    if (!alt.ok()) continue;
    const double span_s = in.last_epoch->SecondsSince(first);
    const TaiTime alt_last{alt->ns + static_cast<int64_t>(span_s * 1e9)};
    const bool plausible = table ? DaysOutside(*alt, alt_last, *table) <= 30 : !PastLeapSecondTable(*alt);
    if (!plausible) continue;
    return absl::StrFormat(" (these times read as %s fall on %s; read as %s%s they fall on %s%s: check --time-scale)",
                           Upper(in.time_scale), DateOf(first), Upper(other),
                           other == TimeScale::kUtc ? " (POSIX)" : "", DateOf(*alt),
                           table ? ", inside the Earth orientation table" : "");
  }
  return "";
}

// The clock offset the rate search found, when it differs from the one used by a nameable amount.
std::optional<double> FoundClockOffset(const VerdictInputs& in) {
  const std::optional<ClockOffsetFound> found = UsableClockSearch(in.clock_search);
  if (!found) return std::nullopt;
  const double used = in.estimate->time_offset_s;
  const double tau = found->refined_tau_s.value_or(found->tau_s);
  if (std::abs(tau - used) < kClockOffsetWorthNamingS) return std::nullopt;
  return tau;
}

std::string DescribeClockOffset(double tau_s) {
  return absl::StrFormat(
      "the INS clock appears %.3f s %s the tracker's (its sample stamped t is the instant "
      "t %s %.3f s)",
      std::abs(tau_s), tau_s > 0 ? "behind" : "ahead of", tau_s > 0 ? "+" : "-", std::abs(tau_s));
}

// The slow error's level on its worst axis, √(σ² + a²/2), and that axis.
double SlowErrorLevel(const InsErrorModel& m, int* worst) {
  double slow = 0;
  for (int a = 0; a < 3; ++a) {
    const double schuler = a < 2 ? m.schuler_amplitude_rad[a] : 0.0;
    const double level = std::sqrt(m.gm_sigma_rad[a] * m.gm_sigma_rad[a] + schuler * schuler / 2);
    if (level > slow) slow = level, *worst = a;
  }
  return slow;
}

// A fitted INS error that no INS shows: the data were misread, not the INS assessed.
template <typename Fail>
void JudgeInsErrorFit(const InsErrorFit& fit, const Fail& fail) {
  const char* names[3] = {"tilt north", "tilt east", "heading"};
  const std::string misread =
      "the data, not the INS, are the likely cause (a quaternion convention, an ENU heading, angles in radians, "
      "a frozen or drifting clock); --ins-error-model none shows the white-noise fit";
  if (fit.requested.kind == InsErrorModelKind::kAuto) {
    for (int a = 0; a < 3; ++a) {
      const AxisFit& af = fit.axes[a];
      if (!af.significant) continue;
      if (af.sigma_at_bound || af.schuler_at_bound) {
        fail(absl::StrFormat("INS error model: the slow error on %s reached the bound of an INS's (Gauss-Markov "
                             "sigma %g deg, Schuler amplitude %g deg); %s",
                             names[a], kMaxGaussMarkovSigmaDeg, kMaxSchulerAmplitudeDeg, misread));
      } else if (af.tau_at_bound) {
        fail(absl::StrFormat("INS error model: the slow error on %s varies faster than an INS's (its correlation "
                             "time reached the lower bound of %g s); %s",
                             names[a], kMinGaussMarkovTauS, misread));
      }
    }
  }
  int worst = 0;
  const double slow = SlowErrorLevel(fit.used, &worst);
  const double white = fit.declared_white_euler_rad.maxCoeff();
  if (white > 0 && slow > kMaxSlowToWhiteRatio * white) {
    fail(absl::StrFormat("INS error model: the slow error on %s (%.3g deg) is %.0f times the declared white noise "
                         "(--ins-noise-deg, at most %.3g deg), more than the %g times a working INS shows; %s",
                         names[worst], slow * kRadToDeg, slow / white, white * kRadToDeg, kMaxSlowToWhiteRatio,
                         misread));
  }
}

}  // namespace

absl::string_view VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kOk: return "VERDICT_OK";
    case Verdict::kSuspect: return "VERDICT_SUSPECT";
    case Verdict::kNotObservable: return "VERDICT_NOT_OBSERVABLE";
  }
  return "VERDICT_UNSPECIFIED";
}

absl::Status ValidateVerdictThresholds(const VerdictThresholds& t) {
  const auto positive = [](double v, absl::string_view name) -> absl::Status {
    if (std::isfinite(v) && v > 0) return absl::OkStatus();
    return absl::InvalidArgumentError(absl::StrFormat("%s = %g; must be positive", name, v));
  };
  RETURN_IF_ERROR(positive(t.max_chi2_per_dof, "max_chi2_per_dof"));
  RETURN_IF_ERROR(positive(t.max_misalignment_deg, "max_misalignment_deg"));
  RETURN_IF_ERROR(positive(t.max_eop_days_outside, "max_eop_days_outside"));
  RETURN_IF_ERROR(positive(t.max_time_offset_sigma_s, "max_time_offset_sigma_s"));
  if (t.min_epochs < 1)
    return absl::InvalidArgumentError(absl::StrFormat("min_epochs = %d; must be at least 1", t.min_epochs));
  if (!(t.max_outlier_fraction > 0 && t.max_outlier_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("max_outlier_fraction = %g; must be within (0, 1)", t.max_outlier_fraction));
  }
  return absl::OkStatus();
}

bool InsErrorImplausible(const InsErrorFit& fit) {
  if (fit.requested.kind == InsErrorModelKind::kAuto) {
    for (const AxisFit& a : fit.axes) {
      if (a.significant && (a.sigma_at_bound || a.schuler_at_bound || a.tau_at_bound)) return true;
    }
  }
  int worst = 0;
  const double white = fit.declared_white_euler_rad.maxCoeff();
  return white > 0 && SlowErrorLevel(fit.used, &worst) > kMaxSlowToWhiteRatio * white;
}

bool FitsBadly(const Estimate& e, int64_t paired, const VerdictThresholds& th) {
  const double outlier_fraction = paired > 0 ? static_cast<double>(e.past_gate) / static_cast<double>(paired) : 0;
  return e.gate_rejected_all || outlier_fraction > th.max_outlier_fraction ||
         (e.dof > 0 && e.ChiSquarePerDof() > th.max_chi2_per_dof) || (e.ins_error && InsErrorImplausible(*e.ins_error));
}

std::optional<ClockOffsetFound> UsableClockSearch(const std::optional<ClockOffsetFound>& found) {
  if (!found || !(found->correlation >= kClockSearchMinCorrelation)) return std::nullopt;
  return found;
}

VerdictReport JudgeAssessment(const VerdictInputs& in, const VerdictThresholds& th) {
  VerdictReport r;
  const Estimate& e = *in.estimate;
  bool suspect = false;
  const auto fail = [&](std::string reason) {
    suspect = true;
    r.reasons.push_back(std::move(reason));
  };
  const std::optional<double> clock = in.estimate_time_offset ? std::nullopt : FoundClockOffset(in);
  const std::string scale_hint = TimeScaleHint(in);
  const double chi2_dof = e.ChiSquarePerDof();
  const double outlier_fraction = in.paired > 0 ? static_cast<double>(e.past_gate) / in.paired : 0;
  const bool misfit = e.dof > 0 && chi2_dof > th.max_chi2_per_dof;
  const bool many_outliers = e.gate_rejected_all || outlier_fraction > th.max_outlier_fraction;
  const bool implausible_ins_error = e.ins_error && InsErrorImplausible(*e.ins_error);

  // The likely causes of a misfit, most likely first.
  std::vector<std::string> causes;
  if (clock) causes.push_back(absl::StrFormat("the INS clock offset (%.3f s, see above)", *clock));
  if (!scale_hint.empty()) causes.push_back("the time scale (see above)");
  causes.push_back("the noise model (--ihdst-noise-arcsec, --ins-noise-deg)");
  if (e.ins_error) causes.push_back("the INS error model (--ins-error-model)");
  if (!clock && !in.estimate_time_offset) causes.push_back("an INS clock offset (--estimate-time-offset)");
  if (scale_hint.empty()) causes.push_back("the time scale (--time-scale)");
  if (in.cause_diagnosed) causes = {"the reading named in the first reason"};

  if (clock && (misfit || many_outliers || implausible_ins_error)) {
    const ClockOffsetFound& found = *in.clock_search;
    fail(absl::StrFormat(
        "time offset: %s: the angular-rate magnitudes of both correlate best there (r = %.2f)%s; rerun with "
        "--estimate-time-offset",
        DescribeClockOffset(*clock), found.correlation,
        found.refined_chi2_per_dof
            ? absl::StrFormat(", and estimating it from there gives chi2/dof = %.2f", *found.refined_chi2_per_dof)
            : ""));
  }
  if (in.paired < th.min_epochs) {
    fail(
        absl::StrFormat("epochs: %d paired, fewer than --min-epochs %d: too few to test the fit against the noise "
                        "model or to trust sigma; give the whole flight (the tracker at 25 Hz gives 100 epochs in "
                        "4 s)",
                        in.paired, th.min_epochs));
  }
  if (misfit) {
    fail(
        absl::StrFormat("fit: chi2/dof = %.3g over %d degrees of freedom exceeds --max-chi2-per-dof %g: the "
                        "residuals are %.3g times the declared noise, so sigma is too optimistic (scaled sigma "
                        "given beside it); likely causes, in order: %s",
                        chi2_dof, e.dof, th.max_chi2_per_dof, std::sqrt(chi2_dof), absl::StrJoin(causes, ", ")));
    r.sigma_scale = std::sqrt(chi2_dof);
  } else if (e.dof > 0 && chi2_dof < kConservativeChi2PerDof) {
    r.notes.push_back(absl::StrFormat(
        "fit: chi2/dof = %.3g: the residuals are %.2g times the declared noise, so sigma is conservative", chi2_dof,
        std::sqrt(chi2_dof)));
  }
  if (e.gate_rejected_all) {
    fail(e.ins_error ? absl::StrFormat("outliers: more than half of the %d epochs fail the %g-sigma gate of the "
                                       "tracker's consistency, too many to be its outliers, so none was rejected; "
                                       "likely causes, in order: %s",
                                       in.paired, in.outlier_sigma.value_or(0), absl::StrJoin(causes, ", "))
                     : absl::StrFormat("outliers: every one of the %d epochs fails the %g-sigma gate, so none was "
                                       "rejected; likely causes, in order: %s",
                                       in.paired, in.outlier_sigma.value_or(0), absl::StrJoin(causes, ", ")));
  } else if (outlier_fraction > th.max_outlier_fraction) {
    fail(
        absl::StrFormat("outliers: %d of %d paired epochs (%.1f%%) fail the %g-sigma gate, more than "
                        "--max-outlier-fraction %g; likely causes, in order: %s",
                        e.past_gate, in.paired, 100 * outlier_fraction, in.outlier_sigma.value_or(0),
                        th.max_outlier_fraction, absl::StrJoin(causes, ", ")));
  }
  if (e.ins_error) JudgeInsErrorFit(*e.ins_error, fail);
  const double y_deg = 2 * std::atan2(e.q_nnp.vec().norm(), std::abs(e.q_nnp.w())) * kRadToDeg;
  // Where the motion does not determine X and Y, the size of Y is not known either.
  if (e.observability == Observability::kOk && y_deg > th.max_misalignment_deg) {
    fail(
        absl::StrFormat("misalignment: %.3g deg exceeds --max-misalignment-deg %g, far more than a working INS "
                        "shows%s; check the time scale (--time-scale), the Earth orientation (--eop), the frame "
                        "model and the INS position",
                        y_deg, th.max_misalignment_deg, scale_hint));
  }
  const EarthOrientationProvider* eop = in.eop;
  const bool dut1_given = eop != nullptr && eop->constants().ut1_minus_utc_s.has_value();
  const std::optional<std::pair<TaiTime, TaiTime>> table = TableSpan(eop ? eop->table() : nullptr);
  if (!dut1_given && !table) {
    fail(
        "Earth orientation: none given, so UT1-UTC = 0 was assumed (it reaches 0.9 s: 13.5 arcsec of yaw); give "
        "--eop with an IERS table (14 C04 or finals2000A) covering the flight, or --dut1");
  } else if (!dut1_given && table && in.first_epoch && in.last_epoch) {
    const double days = DaysOutside(*in.first_epoch, *in.last_epoch, *table);
    if (days > th.max_eop_days_outside) {
      fail(absl::StrFormat(
          "Earth orientation: the flight (%s to %s) reaches %.0f days outside the table %s (%s to "
          "%s), more than --max-eop-days-outside %g; give a table covering the flight%s",
          DateOf(*in.first_epoch), DateOf(*in.last_epoch), days, eop->table()->source(), DateOf(table->first),
          DateOf(table->second), th.max_eop_days_outside, scale_hint.empty() ? "" : ", or" + scale_hint));
    }
  }
  if (in.estimate_time_offset && e.time_offset_estimated) {
    if (in.time_offset_search_s > 0 && std::abs(e.time_offset_s) > in.time_offset_search_s) {
      fail(
          absl::StrFormat("time offset: %.4f s lies outside the search range of +-%g s (--time-offset-search-s); "
                          "widen it, or check that both files cover the same flight",
                          e.time_offset_s, in.time_offset_search_s));
    }
    if (e.time_offset_sigma_s > th.max_time_offset_sigma_s) {
      fail(
          absl::StrFormat("time offset: its sigma %.3g ms exceeds --max-time-offset-sigma-s %g (%g ms): the motion "
                          "does not pin the clocks together; fly faster attitude changes, or measure the offset",
                          e.time_offset_sigma_s * 1e3, th.max_time_offset_sigma_s, th.max_time_offset_sigma_s * 1e3));
    }
  }
  if (e.observability != Observability::kOk) {
    r.verdict = Verdict::kNotObservable;
    r.reasons.push_back(absl::StrFormat(
        "observability: %s: the weakest combination of the six angles has sigma %.3g deg, %.3g times the best "
        "(OK needs at most 0.1 deg and 20 times); rotate about more than one axis (turns with banking, pitch "
        "changes)",
        ObservabilityName(e.observability), e.sigma_worst_rad * kRadToDeg, e.sigma_ratio));
  } else {
    r.verdict = suspect ? Verdict::kSuspect : Verdict::kOk;
  }
  return r;
}

}  // namespace starref
