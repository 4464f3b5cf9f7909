// estimate_command.h — `starref estimate --ihdst F --ins F [--errors-out F] [--reference-out F]`
// (design §9): the whole assessment offline, printing the summary JSON on one line.
#ifndef STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_
#define STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_

#include <functional>
#include <ostream>
#include <string>

#include "absl/status/status.h"
#include "client/cli/cli_options.h"
#include "client/cli/reference_export.h"
#include "core/flight_assessment.h"
#include "formats/attitude_error_csv.h"
#include "formats/sample_readers.h"

namespace starref {

struct EstimateFiles {
  std::string ihdst;
  std::string ins;
  std::string errors_out;          // empty: none; F.json: JSON columns; else CSV. Times in the IHDST file's scale
  ReferenceRequest reference_out;  // path empty: none
  TimeScale ihdst_scale = TimeScale::kGps, ins_scale = TimeScale::kGps;
  QuaternionNormRule quaternion_norm;
};

// The samples the last pass read from each file.
struct InputCounts {
  int64_t ihdst = 0, ins = 0;
};

// `on_error` (optional) also receives each epoch's errors; `counts` (optional) the samples read.
absl::StatusOr<AssessmentResult> RunEstimate(const EstimateFiles& files, const AssessmentOptions& options,
                                             const EopChoice& eop,
                                             const std::function<void(const EpochError&)>& on_error = {},
                                             InputCounts* counts = nullptr);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_ESTIMATE_COMMAND_H_
