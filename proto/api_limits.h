// api_limits.h — the bounds of starref.v1 that clients can rely on: what a request may carry and
// how large a response may grow. Every response fits in 4 MiB, the largest message most gRPC
// clients (Python, Go, Java, C++ with default channel options) accept, whatever the request.
#ifndef STARREF_PROTO_API_LIMITS_H_
#define STARREF_PROTO_API_LIMITS_H_

#include <cstddef>

namespace starref {

inline constexpr size_t kMaxResponseBytes = size_t{4} << 20;

// Strings and repeated fields of requests; past a bound the call is INVALID_ARGUMENT naming the
// field and the bound.
inline constexpr size_t kMaxFlightIdBytes = 256;  // config.flight_id, UTF-8
inline constexpr size_t kMaxNameBytes = 128;      // session_id, stream_id, page_token, request_id, a reader
inline constexpr size_t kMaxReaders = 64;         // config.readers
inline constexpr size_t kMaxEopRows = 40'000;     // earth_orientation.rows: 109 years of daily rows

// Per-sample sizes of the packed responses, with room to spare (a double is 8 bytes, a time up to
// 10), set so that the largest of each stays under 3.5 MiB.
inline constexpr size_t kMaxConvertSamples = 40'000;          // ConvertReference: 88 bytes a sample
inline constexpr size_t kMaxReferencesPerResponse = 30'000;   // ReferenceColumns: 98 bytes an epoch
inline constexpr size_t kMaxErrorsPerPage = 30'000;           // AttitudeErrorColumns: 107 bytes an epoch
inline constexpr size_t kMaxListPageBytes = size_t{3} << 20;  // ListSessions: sessions by size, too

// Warnings listed in a summary or a conversion: the first ones, then one line counting the rest.
inline constexpr size_t kMaxWarningsListed = 100;

}  // namespace starref

#endif  // STARREF_PROTO_API_LIMITS_H_
