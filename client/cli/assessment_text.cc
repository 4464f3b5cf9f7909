#include "client/cli/assessment_text.h"

#include <algorithm>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/strip.h"
#include "core/units.h"

namespace starref {
namespace {

constexpr double kDegToArcsec = 3600;

// "VERDICT_SUSPECT" → "SUSPECT".
std::string Short(const std::string& enum_name, absl::string_view prefix) {
  absl::string_view name = enum_name;
  absl::ConsumePrefix(&name, prefix);
  return std::string(name);
}

std::string VerdictName(v1::Verdict v) {
  return v == v1::VERDICT_UNSPECIFIED ? "none yet" : Short(v1::Verdict_Name(v), "VERDICT_");
}

std::string ObservabilityName(v1::Observability o) {
  return o == v1::OBSERVABILITY_UNSPECIFIED ? "-" : Short(v1::Observability_Name(o), "OBSERVABILITY_");
}

// "  X installation   roll  -0.057912°  ±0.30″ ..." : angles in degrees, σ in arcseconds.
std::string AnglesRow(absl::string_view label, const v1::EulerAnglesDeg& value, const v1::EulerAnglesDeg& sigma) {
  return absl::StrFormat("  %-24s roll %+11.6f° ±%6.2f″   pitch %+11.6f° ±%6.2f″   yaw %+11.6f° ±%6.2f″\n", label,
                         value.roll(), sigma.roll() * kDegToArcsec, value.pitch(), sigma.pitch() * kDegToArcsec,
                         value.yaw(), sigma.yaw() * kDegToArcsec);
}

std::string StatisticsTable(const v1::AttitudeErrorStatistics& before, const v1::AttitudeErrorStatistics* after) {
  const bool percentiles = before.roll().has_p95_abs() || (after != nullptr && after->roll().has_p95_abs());
  std::string text =
      absl::StrFormat("  %-16s %8s %10s %10s %10s %10s", "attitude error, ″", "count", "mean", "std", "rms", "max |.|");
  if (percentiles) absl::StrAppendFormat(&text, " %10s %10s %10s", "p50 |.|", "p95 |.|", "p99 |.|");
  text += "\n";
  const auto rows = [&](absl::string_view when, const v1::AttitudeErrorStatistics& s) {
    for (const auto& [axis, a] : {std::pair<const char*, const v1::AxisStatistics*>{"roll", &s.roll()},
                                  {"pitch", &s.pitch()},
                                  {"yaw", &s.yaw()}}) {
      absl::StrAppendFormat(&text, "  %-6s %-9s %8d %10.2f %10.2f %10.2f %10.2f", when, axis, a->count(),
                            a->mean() * kDegToArcsec, a->std() * kDegToArcsec, a->rms() * kDegToArcsec,
                            a->max_abs() * kDegToArcsec);
      if (percentiles) {
        // Absent where not computed: shown as "-", never as 0.
        for (const auto& [has, v] : {std::pair{a->has_p50_abs(), a->p50_abs()},
                                     {a->has_p95_abs(), a->p95_abs()},
                                     {a->has_p99_abs(), a->p99_abs()}}) {
          text += has ? absl::StrFormat(" %10.2f", v * kDegToArcsec) : absl::StrFormat(" %10s", "-");
        }
      }
      text += "\n";
      when = "";
    }
  };
  if (after == nullptr) {
    rows("after", before);
  } else {
    rows("before", before);
    rows("after", *after);
  }
  return text;
}

std::string Reasons(const google::protobuf::RepeatedPtrField<std::string>& reasons) {
  std::string text;
  for (const std::string& r : reasons) absl::StrAppend(&text, "  - ", r, "\n");
  return text;
}

std::string Warnings(const google::protobuf::RepeatedPtrField<std::string>& warnings) {
  if (warnings.empty()) return "";
  std::string text = "Warnings:\n";
  for (const std::string& w : warnings) absl::StrAppend(&text, "  - ", w, "\n");
  return text;
}

// The INS's own error: its model, spread per navigation axis and the specification's result.
std::string InsErrorText(const v1::InsErrorReport& r) {
  std::string text = absl::StrFormat("\nThe INS's own error: model %s (asked: %s); white noise %.1f″ %.1f″ %.1f″ (R P Y)\n",
                                     r.model_used(), r.model_requested(), r.white_noise_deg().roll() * kDegToArcsec,
                                     r.white_noise_deg().pitch() * kDegToArcsec,
                                     r.white_noise_deg().yaw() * kDegToArcsec);
  const auto pm = [](bool has, double v, bool has_sigma, double s, double scale, int decimals) {
    if (!has) return std::string("-");
    std::string out = absl::StrFormat("%.*f", decimals, v * scale);
    if (has_sigma) absl::StrAppend(&out, " ±", absl::StrFormat("%.*f", decimals, s * scale));
    return out;
  };
  absl::StrAppendFormat(&text, "  %-10s %9s %18s %16s %18s\n", "axis", "std (″)", "Gauss-Markov σ (″)", "τ (s)",
                        "Schuler (″)");
  for (const v1::InsErrorAxis& a : r.navigation_axes()) {
    absl::StrAppendFormat(
        &text, "  %-10s %9.2f %18s %16s %18s\n", a.axis(), a.std_deg() * kDegToArcsec,
        pm(a.has_gm_sigma_deg(), a.gm_sigma_deg(), a.has_gm_sigma_sigma_deg(), a.gm_sigma_sigma_deg(), kDegToArcsec, 1),
        pm(a.has_gm_tau_s(), a.gm_tau_s(), a.has_gm_tau_sigma_s(), a.gm_tau_sigma_s(), 1, 0),
        pm(a.has_schuler_amplitude_deg(), a.schuler_amplitude_deg(), a.has_schuler_amplitude_sigma_deg(),
           a.schuler_amplitude_sigma_deg(), kDegToArcsec, 1));
  }
  for (const v1::InsSpecResult& sr : r.spec_results()) {
    absl::StrAppendFormat(&text, "  spec %-5s %s: %.4f° against %.4f° (confidence %.1f%%)\n", sr.axis(),
                          sr.pass() ? "PASS" : "FAIL", sr.measured_deg(), sr.limit_deg(), 100 * sr.confidence());
  }
  return text;
}

std::string TimeOffset(double offset_s, double sigma_s) {
  if (sigma_s > 0) return absl::StrFormat("%+.3f ms ±%.3f ms (estimated)", offset_s * 1e3, sigma_s * 1e3);
  return absl::StrFormat("%+.3f ms (given)", offset_s * 1e3);
}

}  // namespace

absl::StatusOr<OutputFormat> ParseOutputFormat(const std::string& text) {
  if (text == "json") return OutputFormat::kJson;
  if (text == "text") return OutputFormat::kText;
  return absl::InvalidArgumentError(absl::StrFormat("--format = \"%s\"; must be json or text", text));
}

namespace {

// "Least determined: the common yaw of X and Y, σ 0.67° — fly a bank or a pitch manoeuvre".
std::string Advice(const std::string& direction, bool has_sigma, double sigma_deg, const std::string& advice) {
  if (direction.empty()) return "";
  std::string sigma = "unknown";
  if (has_sigma && sigma_deg < 180) {
    sigma = sigma_deg >= 0.1 ? absl::StrFormat("%.2f°", sigma_deg) : absl::StrFormat("%.2f″", sigma_deg * kDegToArcsec);
  }
  return absl::StrFormat("Least determined: %s, σ %s — %s\n", direction, sigma, advice);
}

}  // namespace

// The diagnosis's findings, the conventions the files were read in and the spans left out.
std::string DiagnosisText(const v1::AssessmentSummary& s) {
  std::string text;
  if (!s.diagnoses().empty()) {
    text += "\nWhat the diagnosis found (the usual mistakes, each tried by reading the data again):\n";
    for (const v1::Diagnosis& d : s.diagnoses()) {
      absl::StrAppendFormat(&text, "  %s %s%s\n", d.explains() ? "[explains]" : "[ ]", d.description(),
                            d.fix().empty() ? "" : absl::StrCat(" — rerun with ", d.fix()));
    }
  }
  if (!s.rejected_segments().empty()) {
    text += "\nLeft out of the estimate:\n";
    for (const v1::RejectedSegment& g : s.rejected_segments()) {
      absl::StrAppendFormat(&text, "  %s to %s  %s, %d samples, %d tracker epochs\n", g.start_utc(), g.end_utc(),
                            v1::DiagnosisCause_Name(g.cause()), g.samples(), g.epochs());
    }
  }
  return text;
}

std::string SummaryText(const v1::AssessmentSummary& s) {
  std::string text = absl::StrFormat("Verdict: %s%s\n", VerdictName(s.verdict()),
                                     s.verdict() == v1::VERDICT_OK ? "" : " — not to be trusted as it stands:");
  text += Reasons(s.verdict_reasons());
  if (s.has_flight_id() || s.has_session_id()) {
    absl::StrAppendFormat(&text, "Flight: %s   session: %s\n", s.has_flight_id() ? s.flight_id() : "-",
                          s.has_session_id() ? s.session_id() : "-");
  }
  absl::StrAppendFormat(&text, "Epochs: %d paired, %d unpaired, %d outliers   from %s to %s\n", s.epochs().paired(),
                        s.epochs().unpaired(), s.epochs().outliers(), s.first_epoch_utc(), s.last_epoch_utc());
  absl::StrAppendFormat(&text, "Observability: %s", ObservabilityName(s.observability()));
  if (s.has_fit_chi2_per_dof())
    absl::StrAppendFormat(&text, "   fit chi2/dof: %.3f (%d dof)", s.fit_chi2_per_dof(), s.fit_dof());
  text += "\n";
  text += Advice(s.weakest_direction(), s.has_weakest_direction_sigma_deg(), s.weakest_direction_sigma_deg(),
                 s.observability_advice());
  text += "\n";
  text += AnglesRow("X installation (C_g^s)", s.installation_error_deg(), s.installation_error_sigma_deg());
  text += AnglesRow("Y misalignment (C_n'^n)", s.misalignment_error_deg(), s.misalignment_error_sigma_deg());
  if (s.has_installation_error_sigma_scaled_deg()) {
    text += AnglesRow("σ scaled by the fit: X", s.installation_error_deg(), s.installation_error_sigma_scaled_deg());
    text += AnglesRow("                     Y", s.misalignment_error_deg(), s.misalignment_error_sigma_scaled_deg());
  }
  absl::StrAppendFormat(&text, "  %-24s %s\n", "INS time offset",
                        TimeOffset(s.time_offset_s(), s.time_offset_sigma_s()));
  if (s.has_clock_drift_ppm()) {
    absl::StrAppendFormat(&text, "  %-24s %+.2f ppm ± %.2f ppm (the offset above is at the flight's middle)\n",
                          "INS clock drift", s.clock_drift_ppm(), s.clock_drift_sigma_ppm());
  }
  text += "\n";
  text += "INS attitude error before and after compensation:\n";
  text += StatisticsTable(s.ame_before_deg(), &s.ame_after_deg());
  text += InsErrorText(s.ins_error());
  text += DiagnosisText(s);
  const std::string warnings = Warnings(s.warnings());
  if (!warnings.empty()) absl::StrAppend(&text, "\n", warnings);
  return text;
}

std::string RunningEstimateText(const v1::RunningEstimate& e) {
  std::string text = absl::StrFormat("Session %s — %s estimate, verdict so far: %s\n", e.session_id(),
                                     e.final() ? "final" : "running", VerdictName(e.verdict()));
  text += Reasons(e.verdict_reasons());
  absl::StrAppendFormat(&text, "Epochs: %d paired, %d unpaired   observability: %s", e.epochs().paired(),
                        e.epochs().unpaired(), ObservabilityName(e.observability()));
  if (e.has_fit_chi2_per_dof()) absl::StrAppendFormat(&text, "   fit chi2/dof: %.3f", e.fit_chi2_per_dof());
  text += "\n";
  text += Advice(e.weakest_direction(), e.has_weakest_direction_sigma_deg(), e.weakest_direction_sigma_deg(),
                 e.observability_advice());
  text += AnglesRow("X installation (C_g^s)", e.installation_error_deg(), e.installation_error_sigma_deg());
  text += AnglesRow("Y misalignment (C_n'^n)", e.misalignment_error_deg(), e.misalignment_error_sigma_deg());
  absl::StrAppendFormat(&text, "  %-24s %+.3f ms\n", "INS time offset", e.time_offset_s() * 1e3);
  absl::StrAppendFormat(&text, "  %-24s %s\n", "INS error model", e.ins_error_model());
  text += StatisticsTable(e.ame_after_deg(), nullptr);
  text += Warnings(e.warnings());
  return text;
}

std::string RunningEstimateLine(const v1::RunningEstimate& e) {
  const v1::EulerAnglesDeg& x = e.installation_error_deg();
  const v1::EulerAnglesDeg& y = e.misalignment_error_deg();
  const auto worst = [](const v1::EulerAnglesDeg& s) {
    return std::max({s.roll(), s.pitch(), s.yaw()}) * kDegToArcsec;
  };
  return absl::StrFormat("%-8s epochs %7d  X %+.5f %+.5f %+.5f°  Y %+.5f %+.5f %+.5f°  σ ≤ %.2f″/%.2f″  %s  %s\n",
                         e.final() ? "final" : "running", e.epochs().paired(), x.roll(), x.pitch(), x.yaw(), y.roll(),
                         y.pitch(), y.yaw(), worst(e.installation_error_sigma_deg()),
                         worst(e.misalignment_error_sigma_deg()), ObservabilityName(e.observability()),
                         VerdictName(e.verdict()));
}

std::string SessionsText(const std::vector<v1::Session>& sessions) {
  // To the millisecond: "2019-08-20T20:00:00.003100000Z" → "2019-08-20T20:00:00.003Z".
  const auto time = [](const std::string& iso) {
    if (iso.empty()) return std::string("-");
    const size_t point = iso.find('.');
    return point == std::string::npos || iso.size() < point + 4 ? iso : iso.substr(0, point + 4) + "Z";
  };
  std::vector<std::vector<std::string>> rows = {{"SESSION", "FLIGHT", "STATE", "CREATED (UTC)", "FIRST EPOCH (UTC)",
                                                 "LAST EPOCH (UTC)", "EPOCHS", "VERDICT", "OBSERVABILITY"}};
  for (const v1::Session& s : sessions) {
    rows.push_back({s.session_id(), s.config().flight_id().empty() ? "-" : s.config().flight_id(),
                    Short(v1::SessionState_Name(s.state()), "SESSION_STATE_"), time(s.config().created_utc()),
                    time(s.first_epoch_utc()), time(s.last_epoch_utc()), absl::StrCat(s.epochs().paired()),
                    s.verdict() == v1::VERDICT_UNSPECIFIED ? "-" : VerdictName(s.verdict()),
                    ObservabilityName(s.observability())});
  }
  std::vector<size_t> width(rows[0].size(), 0);
  for (const auto& row : rows) {
    for (size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  std::string text;
  for (const auto& row : rows) {
    std::string line;
    for (size_t c = 0; c < row.size(); ++c) {
      const bool number = c == 6;  // EPOCHS, right-aligned
      const std::string pad(width[c] - row[c].size(), ' ');
      absl::StrAppend(&line, c == 0 ? "" : "  ", number ? pad + row[c] : row[c] + pad);
    }
    absl::StrAppend(&text, absl::StripTrailingAsciiWhitespace(line), "\n");
  }
  return text;
}

}  // namespace starref
