#include "server/request_bounds.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "proto/api_limits.h"

namespace starref {
namespace {

absl::Status CheckBytes(absl::string_view field, const std::string& value, size_t limit) {
  if (value.size() <= limit) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("%s is %d bytes; the limit is %d bytes", field, value.size(), limit));
}

}  // namespace

absl::Status CheckName(absl::string_view field, const std::string& value) {
  return CheckBytes(field, value, kMaxNameBytes);
}

absl::Status CheckBounds(const v1::EarthOrientationConfig& config, absl::string_view field) {
  if (static_cast<size_t>(config.rows_size()) > kMaxEopRows) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s.rows has %d rows; the limit is %d (daily rows for %d years): send the span of the flight",
                        field, config.rows_size(), kMaxEopRows, kMaxEopRows / 366));
  }
  return absl::OkStatus();
}

absl::Status CheckBounds(const v1::SessionConfig& config, absl::string_view field) {
  RETURN_IF_ERROR(CheckBytes(absl::StrCat(field, ".flight_id"), config.flight_id(), kMaxFlightIdBytes));
  if (static_cast<size_t>(config.readers_size()) > kMaxReaders) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s.readers has %d names; the limit is %d", field, config.readers_size(), kMaxReaders));
  }
  for (int i = 0; i < config.readers_size(); ++i) {
    RETURN_IF_ERROR(CheckName(absl::StrFormat("%s.readers[%d]", field, i), config.readers(i)));
  }
  return CheckBounds(config.earth_orientation(), absl::StrCat(field, ".earth_orientation"));
}

absl::Status CheckBounds(const v1::CreateSessionRequest& request) {
  RETURN_IF_ERROR(CheckName("request_id", request.request_id()));
  return CheckBounds(request.config(), "config");
}

absl::Status CheckBounds(const v1::ListSessionsRequest& request) {
  return CheckName("page_token", request.page_token());
}

absl::Status CheckBounds(const v1::StreamOpen& open) {
  RETURN_IF_ERROR(CheckName("open.session_id", open.session_id()));
  return CheckName("open.stream_id", open.stream_id());
}

absl::Status CheckBounds(const v1::AppendBatchRequest& request) {
  RETURN_IF_ERROR(CheckName("session_id", request.session_id()));
  return CheckName("stream_id", request.stream_id());
}

}  // namespace starref
