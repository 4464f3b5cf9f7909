#include "core/ins_error_model.h"

#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/units.h"

namespace starref {
namespace {

constexpr absl::string_view kSyntax = "auto, none or gm:SIGMA_DEG/TAU_S[,schuler:AMP_DEG]";

absl::Status Bad(absl::string_view text, absl::string_view why) {
  return absl::InvalidArgumentError(
      absl::StrFormat("INS error model \"%s\": %s; must be %s (e.g. gm:0.01/600,schuler:0.008)", text, why, kSyntax));
}

}  // namespace

InsErrorModel InsErrorModel::Fixed(double sigma_rad, double tau_s, double schuler_rad) {
  InsErrorModel m{.kind = InsErrorModelKind::kFixed};
  m.gm_sigma_rad.setConstant(sigma_rad);
  m.gm_tau_s.setConstant(tau_s);
  m.schuler_amplitude_rad.setConstant(schuler_rad);
  return m;
}

absl::StatusOr<InsErrorModel> ParseInsErrorModel(absl::string_view text) {
  const absl::string_view t = absl::StripAsciiWhitespace(text);
  if (t == "auto" || t.empty()) return InsErrorModel::Auto();
  if (t == "none") return InsErrorModel::None();
  absl::string_view rest = t;
  if (!absl::ConsumePrefix(&rest, "gm:")) return Bad(text, "it starts with neither auto, none nor gm:");
  std::vector<absl::string_view> parts = absl::StrSplit(rest, ',');
  std::vector<absl::string_view> gm = absl::StrSplit(parts[0], '/');
  double sigma_deg = 0, tau_s = 0, schuler_deg = 0;
  if (gm.size() != 2 || !absl::SimpleAtod(gm[0], &sigma_deg) || !absl::SimpleAtod(gm[1], &tau_s)) {
    return Bad(text, absl::StrFormat("\"%s\" is not SIGMA_DEG/TAU_S", parts[0]));
  }
  if (!std::isfinite(sigma_deg) || sigma_deg < 0 || sigma_deg > kMaxGaussMarkovSigmaDeg) {
    return Bad(text, absl::StrFormat("σ = %g°, outside [0, %g]°", sigma_deg, kMaxGaussMarkovSigmaDeg));
  }
  if (!std::isfinite(tau_s) || tau_s < kMinGaussMarkovTauS || tau_s > kMaxGaussMarkovTauS) {
    return Bad(text, absl::StrFormat("τ = %g s, outside [%g, %g] s", tau_s, kMinGaussMarkovTauS, kMaxGaussMarkovTauS));
  }
  if (parts.size() > 2) return Bad(text, "more than one part after the Gauss–Markov process");
  if (parts.size() == 2) {
    absl::string_view s = parts[1];
    if (!absl::ConsumePrefix(&s, "schuler:") || !absl::SimpleAtod(s, &schuler_deg)) {
      return Bad(text, absl::StrFormat("\"%s\" is not schuler:AMP_DEG", parts[1]));
    }
    if (!std::isfinite(schuler_deg) || schuler_deg < 0 || schuler_deg > kMaxSchulerAmplitudeDeg) {
      return Bad(text, absl::StrFormat("Schuler amplitude = %g°, outside [0, %g]°", schuler_deg,
                                       kMaxSchulerAmplitudeDeg));
    }
  }
  return InsErrorModel::Fixed(sigma_deg * kDegToRad, tau_s, schuler_deg * kDegToRad);
}

std::string FormatInsErrorModel(const InsErrorModel& m) {
  if (m.kind == InsErrorModelKind::kNone) return "none";
  if (m.kind == InsErrorModelKind::kAuto && !m.HasProcess()) return "auto";
  const double sigma_deg = std::sqrt(m.gm_sigma_rad.squaredNorm() / 3) * kRadToDeg;
  const double tau_s = m.gm_tau_s.mean();
  const double schuler_deg = std::sqrt(m.schuler_amplitude_rad.squaredNorm() / 2) * kRadToDeg;
  std::string out = absl::StrFormat("gm:%.6g/%.6g", sigma_deg, tau_s);
  if (schuler_deg > 0) absl::StrAppendFormat(&out, ",schuler:%.6g", schuler_deg);
  return out;
}

}  // namespace starref
