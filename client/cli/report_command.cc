#include "client/cli/report_command.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "proto/translation.h"
#include "web/report_page.h"

namespace starref {

void AppendShownErrors(const v1::AttitudeErrorColumns& page, v1::AttitudeErrorColumns* out) {
  out->mutable_time_ns()->MergeFrom(page.time_ns());
  out->mutable_before_roll_deg()->MergeFrom(page.before_roll_deg());
  out->mutable_before_pitch_deg()->MergeFrom(page.before_pitch_deg());
  out->mutable_before_yaw_deg()->MergeFrom(page.before_yaw_deg());
  out->mutable_after_roll_deg()->MergeFrom(page.after_roll_deg());
  out->mutable_after_pitch_deg()->MergeFrom(page.after_pitch_deg());
  out->mutable_after_yaw_deg()->MergeFrom(page.after_yaw_deg());
  out->mutable_outlier()->MergeFrom(page.outlier());
}

absl::StatusOr<ReportData> RemoteReportData(const std::string& server, const ClientOptions& connection,
                                            const std::string& session_id) {
  if (session_id.empty()) return absl::InvalidArgumentError("--session is required (or --ihdst and --ins)");
  StarrefClient client(server, connection);
  ReportData data;
  ASSIGN_OR_RETURN(data.session, client.GetSession(session_id));
  ASSIGN_OR_RETURN(data.summary, client.GetSummary(session_id));
  RETURN_IF_ERROR(client.ListAttitudeErrors(
      session_id, [&](const v1::AttitudeErrorColumns& page) { AppendShownErrors(page, &data.errors); },
      kReportMaxPoints));
  data.errors_total = data.summary.epochs().paired();
  return data;
}

absl::Status WriteReport(const ReportData& data, const std::string& web_root, const std::string& out_path) {
  if (out_path.empty()) return absl::InvalidArgumentError("--out is required (the report's HTML file)");
  const std::string json =
      absl::StrCat(R"({"session":)", MessageJson(data.session), R"(,"summary":)", MessageJson(data.summary),
                   R"(,"errors":)", MessageJson(data.errors), R"(,"errors_total":)", data.errors_total, "}");
  ASSIGN_OR_RETURN(const std::string html, SelfContainedReport(web_root, json));
  const std::string partial = out_path + ".partial";
  {
    std::ofstream file(partial, std::ios::binary);
    if (!file)
      return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write (%s)", out_path, std::strerror(errno)));
    file << html;
    file.close();
    if (!file) {
      std::remove(partial.c_str());
      return absl::DataLossError(absl::StrFormat("%s: writing failed", out_path));
    }
  }
  if (std::rename(partial.c_str(), out_path.c_str()) != 0) {
    std::remove(partial.c_str());
    return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write (%s)", out_path, std::strerror(errno)));
  }
  return absl::OkStatus();
}

}  // namespace starref
