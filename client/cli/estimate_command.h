// estimate_command.h — `starref estimate --ihdst F --ins F [--errors-out F]` (design §9): the
// whole assessment offline, printing the summary JSON on one line.
#ifndef STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_
#define STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_

#include <ostream>
#include <string>

#include "absl/status/status.h"
#include "client/cli/cli_options.h"
#include "core/flight_assessment.h"
#include "formats/sample_readers.h"

namespace starref {

struct EstimateFiles {
  std::string ihdst;
  std::string ins;
  std::string errors_out;  // empty: no per-epoch CSV, written with the IHDST file's times
  TimeScale ihdst_scale = TimeScale::kGps, ins_scale = TimeScale::kGps;
  QuaternionNormRule quaternion_norm;
};

// Header of the per-epoch error CSV (--errors-out, `starref errors`).
inline constexpr char kAttitudeErrorCsvHeader[] =
    "time,before_roll_deg,before_pitch_deg,before_yaw_deg,after_roll_deg,after_pitch_deg,"
    "after_yaw_deg,before_rx_deg,before_ry_deg,before_rz_deg,after_rx_deg,after_ry_deg,"
    "after_rz_deg,outlier";

// One row of that CSV; the time is written in `scale` (ISO 8601 for UTC).
std::string AttitudeErrorCsvRow(const EpochError& e, TimeScale scale);

absl::StatusOr<AssessmentResult> RunEstimate(const EstimateFiles& files, const AssessmentOptions& options,
                                             const EopChoice& eop);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_
