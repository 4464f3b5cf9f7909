// request_bounds.h — every string and repeated field a request carries checked against its bound
// (proto/api_limits.h) before anything else looks at it, so that no request makes the server hold,
// echo or answer more than the bounds allow. INVALID_ARGUMENT names the field, its size and the
// bound; the value itself is never echoed.
#ifndef STARREF_SERVER_REQUEST_BOUNDS_H_
#define STARREF_SERVER_REQUEST_BOUNDS_H_

#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "starref/v1/starref.pb.h"

namespace starref {

// A session id, stream id, page token or request id: at most kMaxNameBytes.
absl::Status CheckName(absl::string_view field, const std::string& value);
absl::Status CheckBounds(const v1::SessionConfig& config, absl::string_view field);
absl::Status CheckBounds(const v1::EarthOrientationConfig& config, absl::string_view field);
absl::Status CheckBounds(const v1::CreateSessionRequest& request);
absl::Status CheckBounds(const v1::ListSessionsRequest& request);
absl::Status CheckBounds(const v1::StreamOpen& open);
absl::Status CheckBounds(const v1::AppendBatchRequest& request);

}  // namespace starref

#endif  // STARREF_SERVER_REQUEST_BOUNDS_H_
