#include "formats/attitude_error_csv.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/units.h"

namespace starref {
namespace {

std::string TimeText(int64_t t_ns, TimeScale scale) {
  const TaiTime t{t_ns};
  if (scale == TimeScale::kUtc) return FormatIsoUtc(t);
  absl::StatusOr<int64_t> ns = FromTai(scale, t, nullptr);
  return ns.ok() ? FormatDecimalSeconds(*ns) : FormatIsoUtc(t);
}

std::string Deg(double rad) { return absl::StrFormat("%.9f", rad * kRadToDeg); }

}  // namespace

std::string AttitudeErrorCsvRow(const EpochError& e, TimeScale scale) {
  return absl::StrCat(TimeText(e.t_ns, scale), ",", Deg(e.before.roll), ",", Deg(e.before.pitch), ",",
                      Deg(e.before.yaw), ",", Deg(e.after.roll), ",", Deg(e.after.pitch), ",", Deg(e.after.yaw), ",",
                      Deg(e.rotation_before.x()), ",", Deg(e.rotation_before.y()), ",", Deg(e.rotation_before.z()), ",",
                      Deg(e.rotation_after.x()), ",", Deg(e.rotation_after.y()), ",", Deg(e.rotation_after.z()), ",",
                      e.outlier ? 1 : 0);
}

}  // namespace starref
