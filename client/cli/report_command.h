// report_command.h — `starref report --out F.html`: the flight report as one self-contained HTML
// file (web/report_page.h), from a server's finalised session or offline from the two files.
#ifndef STARREF_CLIENT_CLI_REPORT_COMMAND_H_
#define STARREF_CLIENT_CLI_REPORT_COMMAND_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "client/starref_client.h"
#include "starref/v1/starref.pb.h"

namespace starref {

// The points of the report's time series and histograms (evenly spaced when the flight has
// more epochs); its statistics are the summary's, over every epoch.
inline constexpr uint32_t kReportMaxPoints = 10000;

struct ReportData {
  // Its config, server_version and earth_orientation_source are the provenance: options, noise
  // model, frame model, time scale, version, Earth orientation.
  v1::Session session;
  v1::AssessmentSummary summary;
  v1::AttitudeErrorColumns errors;  // time_ns, before_* and after_* Euler errors, outlier
  uint64_t errors_total = 0;        // epochs in the flight (errors holds at most kReportMaxPoints)
};

// The columns of `page` the report draws, appended to `out` (the rotation vectors would double
// the file for nothing).
void AppendShownErrors(const v1::AttitudeErrorColumns& page, v1::AttitudeErrorColumns* out);

absl::StatusOr<ReportData> RemoteReportData(const std::string& server, const ClientOptions& connection,
                                            const std::string& session_id);

// Writes the report to `out_path` (a partial file never stays behind).
absl::Status WriteReport(const ReportData& data, const std::string& web_root, const std::string& out_path);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_REPORT_COMMAND_H_
