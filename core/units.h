// units.h — angle and time unit constants. Radians and seconds inside the core; degrees,
// arcseconds and milliarcseconds only at the edges.
#ifndef STARREF_CORE_UNITS_H_
#define STARREF_CORE_UNITS_H_

#include <numbers>

namespace starref {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;
inline constexpr double kArcsecToRad = kDegToRad / 3600.0;
inline constexpr double kRadToArcsec = 1.0 / kArcsecToRad;
inline constexpr double kMasToRad = kArcsecToRad / 1000.0;
inline constexpr double kRadToMas = 1.0 / kMasToRad;
inline constexpr double kRadToMicroarcsec = kRadToMas * 1000.0;
inline constexpr double kSecondsPerDay = 86400.0;

}  // namespace starref

#endif  // STARREF_CORE_UNITS_H_
