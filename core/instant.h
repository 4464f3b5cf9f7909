// instant.h — TaiTime, the one internal instant (design §3): what every sample time becomes.
// Its own header so that what only names instants (warnings) needs none of the time scales.
#ifndef STARREF_CORE_INSTANT_H_
#define STARREF_CORE_INSTANT_H_

#include <compare>
#include <cstdint>

namespace starref {

// An instant: nanoseconds since 1958-01-01T00:00:00 TAI (int64 covers ±292 years).
struct TaiTime {
  int64_t ns = 0;
  auto operator<=>(const TaiTime&) const = default;
  double SecondsSince(TaiTime earlier) const { return static_cast<double>(ns - earlier.ns) * 1e-9; }
};

}  // namespace starref

#endif  // STARREF_CORE_INSTANT_H_
