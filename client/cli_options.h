// cli_options.h — the command-line options shared by the commands (DESIGN §9), read from Abseil
// flags into the core's option structs. Every error names the flag and its value.
#ifndef STARREF_CLIENT_CLI_OPTIONS_H_
#define STARREF_CLIENT_CLI_OPTIONS_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/eop.h"
#include "core/flight_assessment.h"
#include "core/time.h"
#include "proto/translation.h"

namespace starref {

// The Earth orientation options: --eop (loaded here), --dut1/--xp/--yp, --eop-outside.
struct EopChoice {
  std::optional<EopTable> table;
  EopConstants constants;
  EopOutsidePolicy outside = EopOutsidePolicy::kNearestWithWarning;
  EarthOrientationProvider Provider() const {
    return EarthOrientationProvider(table ? &*table : nullptr, constants, outside);
  }
};

absl::StatusOr<TimeScale> TimeScaleFromFlags();
absl::StatusOr<FrameModel> FrameModelFromFlags();
absl::StatusOr<AberrationTerms> AberrationFromFlags();
absl::StatusOr<EopChoice> EopFromFlags();
absl::StatusOr<AssessmentOptions> AssessmentOptionsFromFlags();

// The session configuration the remote commands send: the same flags, as given (so the server
// computes exactly what the offline command computes), with `flight_id`. The Earth orientation
// is left to the caller.
absl::StatusOr<v1::SessionConfig> SessionConfigFromFlags(const std::string& flight_id);

// "a,b,c" → exactly `n` finite numbers; errors name `flag`.
absl::StatusOr<std::vector<double>> NumberList(const std::string& text, size_t n, absl::string_view flag);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_OPTIONS_H_
