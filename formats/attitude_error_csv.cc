#include "formats/attitude_error_csv.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/units.h"
#include "formats/json_columns.h"

namespace starref {
namespace {

std::string Deg(double rad) { return absl::StrFormat("%.9f", rad * kRadToDeg); }

}  // namespace

std::string AttitudeErrorCsvRow(const EpochError& e, TimeScale scale) {
  return absl::StrCat(SampleTimeText(TaiTime{e.t_ns}, scale), ",", Deg(e.before.roll), ",", Deg(e.before.pitch), ",",
                      Deg(e.before.yaw), ",", Deg(e.after.roll), ",", Deg(e.after.pitch), ",", Deg(e.after.yaw), ",",
                      Deg(e.rotation_before.x()), ",", Deg(e.rotation_before.y()), ",", Deg(e.rotation_before.z()), ",",
                      Deg(e.rotation_after.x()), ",", Deg(e.rotation_after.y()), ",", Deg(e.rotation_after.z()), ",",
                      e.outlier ? 1 : 0);
}

void WriteAttitudeErrorsJson(std::ostream& out, TimeScale scale, const std::vector<EpochError>& errors) {
  std::vector<JsonColumn> columns;
  columns.push_back({"time", [&](size_t i, std::string* o) { AppendJsonTime(TaiTime{errors[i].t_ns}, scale, o); }});
  const auto degrees = [&](const char* name, double (*get)(const EpochError&)) {
    columns.push_back(
        {name, [&errors, get](size_t i, std::string* o) { AppendShortestNumber(get(errors[i]) * kRadToDeg, o); }});
  };
  degrees("before_roll_deg", [](const EpochError& e) { return e.before.roll; });
  degrees("before_pitch_deg", [](const EpochError& e) { return e.before.pitch; });
  degrees("before_yaw_deg", [](const EpochError& e) { return e.before.yaw; });
  degrees("after_roll_deg", [](const EpochError& e) { return e.after.roll; });
  degrees("after_pitch_deg", [](const EpochError& e) { return e.after.pitch; });
  degrees("after_yaw_deg", [](const EpochError& e) { return e.after.yaw; });
  degrees("before_rx_deg", [](const EpochError& e) { return e.rotation_before.x(); });
  degrees("before_ry_deg", [](const EpochError& e) { return e.rotation_before.y(); });
  degrees("before_rz_deg", [](const EpochError& e) { return e.rotation_before.z(); });
  degrees("after_rx_deg", [](const EpochError& e) { return e.rotation_after.x(); });
  degrees("after_ry_deg", [](const EpochError& e) { return e.rotation_after.y(); });
  degrees("after_rz_deg", [](const EpochError& e) { return e.rotation_after.z(); });
  columns.push_back({"outlier", [&](size_t i, std::string* o) { *o += errors[i].outlier ? "true" : "false"; }});
  WriteJsonColumns(out, scale, {}, errors.size(), columns);
}

}  // namespace starref
