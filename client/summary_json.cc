#include "client/summary_json.h"

#include <array>
#include <charconv>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/units.h"

namespace starref {
namespace {

std::string Angles(double roll, double pitch, double yaw) {
  return absl::StrCat("{\"roll\": ", JsonNumber(roll * kRadToDeg), ", \"pitch\": ",
                      JsonNumber(pitch * kRadToDeg), ", \"yaw\": ", JsonNumber(yaw * kRadToDeg), "}");
}

std::string Axis(const AxisStatistics& a) {
  const auto d = [](double v) { return JsonNumber(v * kRadToDeg); };
  return absl::StrCat("{\"count\": ", a.count, ", \"mean\": ", d(a.mean), ", \"std\": ", d(a.std),
                      ", \"rms\": ", d(a.rms), ", \"max_abs\": ", d(a.max_abs), ", \"p50_abs\": ",
                      d(a.p50_abs), ", \"p95_abs\": ", d(a.p95_abs), ", \"p99_abs\": ", d(a.p99_abs), "}");
}

std::string Statistics(const AttitudeErrorStatistics& s) {
  return absl::StrCat("{\"roll\": ", Axis(s.roll), ", \"pitch\": ", Axis(s.pitch), ", \"yaw\": ", Axis(s.yaw), "}");
}

}  // namespace

std::string JsonString(absl::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += absl::StrFormat("\\u%04x", static_cast<int>(c));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "\"NaN\"";  // proto3 JSON's spelling; never expected here
  std::array<char, 32> buf;
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  std::string s(buf.data(), end);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string AssessmentSummaryJson(const AssessmentResult& r, const SummaryIdentity& identity) {
  const Estimate& e = r.estimate;
  const EulerZyx x = EulerFromQuaternion(e.q_x), y = EulerFromQuaternion(e.q_y);
  std::string out = "{";
  if (!identity.session_id.empty()) {
    absl::StrAppend(&out, "\"session_id\": ", JsonString(identity.session_id), ", \"flight_id\": ",
                    JsonString(identity.flight_id), ", ");
  }
  std::vector<std::string> warnings;
  for (const std::string& w : r.warnings) warnings.push_back(JsonString(w));
  absl::StrAppend(
      &out, "\"epochs\": {\"paired\": ", r.paired, ", \"unpaired\": ", r.unpaired, ", \"outliers\": ", r.outliers,
      "}, \"installation_error_deg\": ", Angles(x.roll, x.pitch, x.yaw),
      ", \"installation_error_sigma_deg\": ", Angles(e.x_euler_sigma[0], e.x_euler_sigma[1], e.x_euler_sigma[2]),
      ", \"misalignment_error_deg\": ", Angles(y.roll, y.pitch, y.yaw),
      ", \"misalignment_error_sigma_deg\": ", Angles(e.y_euler_sigma[0], e.y_euler_sigma[1], e.y_euler_sigma[2]),
      ", \"time_offset_s\": ", JsonNumber(e.time_offset_s), ", \"time_offset_sigma_s\": ",
      JsonNumber(e.time_offset_sigma_s), ", \"observability\": ", JsonString(ObservabilityName(e.observability)),
      ", \"ame_before_deg\": ", Statistics(r.before), ", \"ame_after_deg\": ", Statistics(r.after),
      ", \"frame_model\": ",
      JsonString(r.frame_model == FrameModel::kPaper ? "FRAME_MODEL_PAPER" : "FRAME_MODEL_IAU2006"),
      ", \"warnings\": [", absl::StrJoin(warnings, ", "), "]}");
  return out;
}

}  // namespace starref
