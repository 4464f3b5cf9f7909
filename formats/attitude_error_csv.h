// attitude_error_csv.h — the per-epoch attitude-error CSV (design §9): `starref estimate
// --errors-out`, `starref errors`, and the server's GET …/attitude-errors with Accept: text/csv.
#ifndef STARREF_FORMATS_ATTITUDE_ERROR_CSV_H_
#define STARREF_FORMATS_ATTITUDE_ERROR_CSV_H_

#include <ostream>
#include <string>
#include <vector>

#include "core/assessment.h"
#include "core/time.h"

namespace starref {

// The header row (after the "# time_scale: …" line).
inline constexpr char kAttitudeErrorCsvHeader[] =
    "time,before_roll_deg,before_pitch_deg,before_yaw_deg,after_roll_deg,after_pitch_deg,"
    "after_yaw_deg,before_rx_deg,before_ry_deg,before_rz_deg,after_rx_deg,after_ry_deg,"
    "after_rz_deg,outlier";

// One row, without its newline; the time is written in `scale` (ISO 8601 for UTC), angles in
// degrees with 9 decimals.
std::string AttitudeErrorCsvRow(const EpochError& e, TimeScale scale);

// The same columns as JSON (formats/json_columns.h), angles in degrees at full precision and
// `outlier` as true/false.
void WriteAttitudeErrorsJson(std::ostream& out, TimeScale scale, const std::vector<EpochError>& errors);

}  // namespace starref

#endif  // STARREF_FORMATS_ATTITUDE_ERROR_CSV_H_
