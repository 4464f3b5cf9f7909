// ins_characterization.h — the INS's own error as a flight shows it (design §7): its spread per
// Euler axis and per navigation axis, its stability as an Allan deviation against averaging time,
// and, with a specification, whether it meets it and with what confidence.
#ifndef STARREF_CORE_INS_CHARACTERIZATION_H_
#define STARREF_CORE_INS_CHARACTERIZATION_H_

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

// Overlapping Allan deviation of an angle series sampled every `step_s`: at averaging times
// m·step_s for m = 1, 2, 4, … while m ≤ N/4,
//   σ²(m) = Σ_k (ȳ_{k+m} − ȳ_k)² / (2 (N − 2m + 1)),  ȳ_k the mean of y_k … y_{k+m−1}.
// Of an angle, not a rate: its units are the angle's, and it shows how well the error averages.
struct AllanDeviation {
  std::vector<double> tau_s;
  std::array<std::vector<double>, 3> euler_rad;  // roll, pitch, yaw
};
std::vector<double> OverlappingAllanDeviation(std::span<const float> values, std::vector<int>* m_out);

// The number of effectively independent values in a correlated series: N / (1 + 2 Σ ρ_k) over
// one-second means, the sum stopping where ρ first falls below 0.05 (Sokal's window). At least 1.
double EffectiveSampleCount(std::span<const float> values, double step_s);

// An INS attitude specification: the heading and the tilt (roll and pitch each), as 1σ (an RMS)
// or as a 95% bound on |error| (tested as 1.96 σ). 0: that axis not specified.
struct InsSpec {
  double heading_rad = 0;
  double tilt_rad = 0;
  bool percent95 = false;
  bool empty() const { return heading_rad == 0 && tilt_rad == 0; }
};
// "heading=0.1,tilt=0.05[,level=1sigma|95%]" in degrees; errors name the part and the syntax.
absl::StatusOr<InsSpec> ParseInsSpec(absl::string_view text);
std::string FormatInsSpec(const InsSpec& spec);

struct InsSpecResult {
  std::string axis;         // "roll", "pitch" (against the tilt) or "yaw" (against the heading)
  double limit_rad = 0;     // as specified
  double measured_rad = 0;  // the RMS (1σ), or the 95th percentile of |error| (95%)
  bool pass = false;
  // The probability that the INS's true RMS is on the side of the limit the verdict says, from
  // the χ² distribution of the RMS with the series' effective sample count.
  double confidence = 0;
  double effective_samples = 0;
};
// One axis: `values` the INS's error after compensation (Ŷ₀ B against A X̂: its slow error and
// its noise, the constant misalignment Ŷ₀ reported apart), `step_s` their spacing.
InsSpecResult JudgeInsSpecAxis(absl::string_view axis, std::span<const float> values, double step_s,
                               double limit_rad, bool percent95);

struct InsErrorCharacterization {
  Eigen::Vector3d navigation_std_rad = Eigen::Vector3d::Zero();  // tilt north, tilt east, heading
  AllanDeviation allan;
  InsSpec spec_given;
  std::vector<InsSpecResult> spec;
};

}  // namespace starref

#endif  // STARREF_CORE_INS_CHARACTERIZATION_H_
