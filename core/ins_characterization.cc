#include "core/ins_characterization.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "boost/math/special_functions/gamma.hpp"
#include "core/units.h"

namespace starref {

std::vector<double> OverlappingAllanDeviation(std::span<const float> values, std::vector<int>* m_out) {
  const size_t n = values.size();
  std::vector<double> cumulative(n + 1, 0.0);
  for (size_t i = 0; i < n; ++i) cumulative[i + 1] = cumulative[i] + values[i];
  std::vector<double> out;
  if (m_out != nullptr) m_out->clear();
  for (size_t m = 1; 4 * m <= n; m *= 2) {
    double sum = 0;
    const size_t terms = n - 2 * m + 1;
    for (size_t k = 0; k < terms; ++k) {
      const double a = cumulative[k + m] - cumulative[k], b = cumulative[k + 2 * m] - cumulative[k + m];
      const double d = (b - a) / static_cast<double>(m);
      sum += d * d;
    }
    out.push_back(std::sqrt(sum / (2.0 * static_cast<double>(terms))));
    if (m_out != nullptr) m_out->push_back(static_cast<int>(m));
  }
  return out;
}

double EffectiveSampleCount(std::span<const float> values, double step_s) {
  const size_t n = values.size();
  if (n < 2) return static_cast<double>(n);
  const size_t per = std::max<size_t>(1, static_cast<size_t>(std::llround(1.0 / std::max(step_s, 1e-9))));
  std::vector<double> means;
  for (size_t k = 0; k + per <= n; k += per) {
    double s = 0;
    for (size_t i = k; i < k + per; ++i) s += values[i];
    means.push_back(s / static_cast<double>(per));
  }
  const size_t m = means.size();
  if (m < 4) return static_cast<double>(m);
  double mean = 0;
  for (double v : means) mean += v;
  mean /= static_cast<double>(m);
  double c0 = 0;
  for (double v : means) c0 += (v - mean) * (v - mean);
  if (c0 <= 0) return static_cast<double>(m);
  double tau_int = 1;
  for (size_t lag = 1; lag < m / 4; ++lag) {
    double c = 0;
    for (size_t k = 0; k + lag < m; ++k) c += (means[k] - mean) * (means[k + lag] - mean);
    const double rho = c / c0;
    if (rho < 0.05) break;
    tau_int += 2 * rho;
  }
  // The one-second means of a white series are independent, each worth `per` values.
  const double independent_means = static_cast<double>(m) / tau_int;
  return std::max(1.0, tau_int <= 1 ? static_cast<double>(n) : independent_means);
}

absl::StatusOr<InsSpec> ParseInsSpec(absl::string_view text) {
  const auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--ins-spec \"%s\": %s; must be heading=DEG,tilt=DEG[,level=1sigma|95%%] (e.g. heading=0.1,tilt=0.05)",
        text, why));
  };
  InsSpec spec;
  for (absl::string_view part : absl::StrSplit(absl::StripAsciiWhitespace(text), ',', absl::SkipEmpty())) {
    std::vector<absl::string_view> kv = absl::StrSplit(part, absl::MaxSplits('=', 1));
    if (kv.size() != 2) return bad(absl::StrFormat("\"%s\" is not KEY=VALUE", part));
    if (kv[0] == "level") {
      if (kv[1] == "95%" || kv[1] == "95") {
        spec.percent95 = true;
      } else if (kv[1] != "1sigma") {
        return bad(absl::StrFormat("level \"%s\" is neither 1sigma nor 95%%", kv[1]));
      }
      continue;
    }
    double deg = 0;
    if (!absl::SimpleAtod(kv[1], &deg) || !std::isfinite(deg) || deg <= 0 || deg > 10) {
      return bad(absl::StrFormat("%s = \"%s\" is not a number in (0, 10] degrees", kv[0], kv[1]));
    }
    if (kv[0] == "heading") {
      spec.heading_rad = deg * kDegToRad;
    } else if (kv[0] == "tilt") {
      spec.tilt_rad = deg * kDegToRad;
    } else {
      return bad(absl::StrFormat("unknown key \"%s\"", kv[0]));
    }
  }
  if (spec.empty()) return bad("neither heading nor tilt given");
  return spec;
}

std::string FormatInsSpec(const InsSpec& spec) {
  std::vector<std::string> parts;
  if (spec.heading_rad > 0) parts.push_back(absl::StrFormat("heading=%.6g", spec.heading_rad * kRadToDeg));
  if (spec.tilt_rad > 0) parts.push_back(absl::StrFormat("tilt=%.6g", spec.tilt_rad * kRadToDeg));
  parts.push_back(spec.percent95 ? "level=95%" : "level=1sigma");
  return absl::StrJoin(parts, ",");
}

InsSpecResult JudgeInsSpecAxis(absl::string_view axis, std::span<const float> values, double step_s,
                               double limit_rad, bool percent95) {
  InsSpecResult r{.axis = std::string(axis), .limit_rad = limit_rad};
  if (values.empty() || !(limit_rad > 0)) return r;
  double sum_sq = 0;
  for (float v : values) sum_sq += static_cast<double>(v) * v;
  const double rms = std::sqrt(sum_sq / static_cast<double>(values.size()));
  if (percent95) {
    std::vector<float> abs(values.begin(), values.end());
    for (float& v : abs) v = std::abs(v);
    const size_t k = std::min(abs.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(abs.size() - 1)));
    std::nth_element(abs.begin(), abs.begin() + k, abs.end());
    r.measured_rad = abs[k];
  } else {
    r.measured_rad = rms;
  }
  r.pass = r.measured_rad <= limit_rad;
  // The RMS's distribution: N_eff r² / σ² ~ χ²(N_eff). P(σ ≤ σ_limit) = Q(N_eff / 2, N_eff r² / (2 σ_limit²)).
  const double sigma_limit = percent95 ? limit_rad / 1.96 : limit_rad;
  const double n_eff = EffectiveSampleCount(values, step_s);
  r.effective_samples = n_eff;
  const double within = boost::math::gamma_q(n_eff / 2, n_eff * rms * rms / (2 * sigma_limit * sigma_limit));
  r.confidence = r.pass ? within : 1 - within;
  return r;
}

}  // namespace starref
