// cli_options.h — the command-line options shared by the commands (design §9), read from Abseil
// flags into the core's option structs. Every error names the flag and its value.
#ifndef STARREF_CLIENT_CLI_CLI_OPTIONS_H_
#define STARREF_CLIENT_CLI_CLI_OPTIONS_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/eop.h"
#include "core/flight_assessment.h"
#include "core/time.h"
#include "formats/sample_readers.h"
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
  std::string SourceText() const { return EarthOrientationSourceText(table ? &*table : nullptr, constants); }
  // The same with the table named by its file name only: what a simulated file records in its
  // "# earth_orientation:" line, and what an estimate compares with it.
  std::string Identity() const;
};

absl::StatusOr<TimeScale> TimeScaleFromFlags();
// The scale --time-scale names if it was given on the command line.
absl::StatusOr<std::optional<TimeScale>> GivenTimeScaleFromFlags();
// The scales to read an IHDST and an INS file in: what each declares ("# time_scale: …"), else
// --ihdst-time-scale / --ins-time-scale, else --time-scale [gps]; a contradiction is refused.
struct FileTimeScales {
  TimeScale ihdst = TimeScale::kGps, ins = TimeScale::kGps;
};
absl::StatusOr<FileTimeScales> FileTimeScalesFromFlags(const std::string& ihdst_path, const std::string& ins_path);
absl::StatusOr<FrameModel> FrameModelFromFlags();
absl::StatusOr<AberrationTerms> AberrationFromFlags();
absl::StatusOr<EopChoice> EopFromFlags();
absl::StatusOr<AssessmentOptions> AssessmentOptionsFromFlags();
// --ihdst-quaternion-frame, --ihdst-quaternion-order, --ins-quaternion-frame, --ins-quaternion-order,
// --ins-heading, --ins-angle-unit, --ins-frame.
absl::StatusOr<InputConventions> InputConventionsFromFlags();

// The session configuration the remote commands send: the same flags, as given (so the server
// computes exactly what the offline command computes), with `flight_id`. The Earth orientation
// is left to the caller.
absl::StatusOr<v1::SessionConfig> SessionConfigFromFlags(const std::string& flight_id);

// --quaternion-norm-tolerance: a fixed tolerance, or (0, the default) the rule by decimals.
absl::StatusOr<QuaternionNormRule> QuaternionNormRuleFromFlags();

// "a,b,c" → exactly `n` finite numbers; errors name `flag`.
absl::StatusOr<std::vector<double>> NumberList(const std::string& text, size_t n, absl::string_view flag);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_CLI_OPTIONS_H_
