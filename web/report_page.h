// report_page.h — the flight report as one HTML file: the session page with its styles, its
// scripts, the chart library and the flight's data inline, opening from file:// with no server
// and no network (the file to archive with the flight).
#ifndef STARREF_WEB_REPORT_PAGE_H_
#define STARREF_WEB_REPORT_PAGE_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

// `data_json`: what the page would fetch from a server, as one JSON object
//   {"starref_version": "…", "session": Session, "summary": AssessmentSummary,
//    "errors": AttitudeErrorColumns (at most the points shown), "errors_total": N}
// in the proto3 JSON of those messages.
absl::StatusOr<std::string> SelfContainedReport(const std::string& web_root, absl::string_view data_json);

}  // namespace starref

#endif  // STARREF_WEB_REPORT_PAGE_H_
