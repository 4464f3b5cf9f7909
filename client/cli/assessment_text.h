// assessment_text.h — `--format text`: the assessment as an engineer reads it. The verdict first
// with its reasons, X and Y in degrees with σ in arcseconds, the time offset in milliseconds, the
// epochs, the attitude-error statistics as a table, the warnings. JSON (the default) stays the
// contract; this is for eyes.
#ifndef STARREF_CLIENT_CLI_ASSESSMENT_TEXT_H_
#define STARREF_CLIENT_CLI_ASSESSMENT_TEXT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "starref/v1/starref.pb.h"

namespace starref {

enum class OutputFormat { kJson, kText };
// "json" or "text"; the error names --format.
absl::StatusOr<OutputFormat> ParseOutputFormat(const std::string& text);

// The summary in lines ending with '\n'.
std::string SummaryText(const v1::AssessmentSummary& summary);
// A running estimate as a few lines (watch --format text redraws them; the final one, with
// percentiles, is a whole summary's table).
std::string RunningEstimateText(const v1::RunningEstimate& estimate);
// One line per running estimate (stream --format text).
std::string RunningEstimateLine(const v1::RunningEstimate& estimate);
// Sessions as a table with a header row.
std::string SessionsText(const std::vector<v1::Session>& sessions);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_ASSESSMENT_TEXT_H_
