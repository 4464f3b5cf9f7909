// summary_json.h — the summary JSON of DESIGN §9: the proto3 JSON form of
// starref.v1.AssessmentSummary with the proto field names kept, on one line.
// (Written by hand until the API's proto exists; the field names and shapes are the contract.)
#ifndef STARREF_CLIENT_SUMMARY_JSON_H_
#define STARREF_CLIENT_SUMMARY_JSON_H_

#include <string>

#include "core/flight_assessment.h"

namespace starref {

struct SummaryIdentity {
  std::string session_id;  // empty for offline commands: the fields are then left out
  std::string flight_id;
};

std::string AssessmentSummaryJson(const AssessmentResult& result, const SummaryIdentity& identity = {});

// JSON string literal with escapes.
std::string JsonString(absl::string_view s);
// Shortest decimal that reads back to the same double ("0.0" style for integers kept as numbers).
std::string JsonNumber(double v);

}  // namespace starref

#endif  // STARREF_CLIENT_SUMMARY_JSON_H_
