// checks.h — validation of numbers at the core's edges. Every error names the field, the value
// and the constraint it breaks, e.g. "lat_deg = 91; must be within [-90, 90]".
#ifndef STARREF_CORE_CHECKS_H_
#define STARREF_CORE_CHECKS_H_

#include <string>

#include "absl/strings/string_view.h"

#include "absl/status/status.h"

namespace starref {

// At most 80 bytes of `value` for a message, then "…" and the full length (a field of a binary
// or a wrong file can be megabytes long). Control bytes and bytes that are not UTF-8 are shown as
// \xNN, so that what a client sent can neither break a log line nor a JSON or gRPC message.
std::string Excerpt(absl::string_view value);

// InvalidArgument unless `value` is finite.
absl::Status CheckFinite(double value, absl::string_view field);

// InvalidArgument unless `value` is finite and lo ≤ value ≤ hi.
absl::Status CheckInRange(double value, double lo, double hi, absl::string_view field);

// InvalidArgument unless `value` is finite and lo ≤ value < hi.
absl::Status CheckInHalfOpenRange(double value, double lo, double hi, absl::string_view field);

}  // namespace starref

#endif  // STARREF_CORE_CHECKS_H_
