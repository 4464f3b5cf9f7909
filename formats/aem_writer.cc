#include "formats/aem_writer.h"

#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/str_format.h"
#include "core/rotation.h"

namespace starref {
namespace {

// 15 decimals, and never "-0.000…" (504.0-B-2 6.8.5 does not allow -0).
std::string Component(double v) {
  if (std::abs(v) < 5e-16) v = 0;
  return absl::StrFormat("%.15f", v);
}

}  // namespace

void WriteAem(std::ostream& out, const AemSegmentToWrite& s, std::span<const TimedAttitude> attitudes) {
  out << "CCSDS_AEM_VERS = 2.0\n";
  for (const std::string& c : s.header_comments) out << "COMMENT " << c << '\n';
  out << "CREATION_DATE = " << FormatCalendarTime(TimeScale::kUtc, s.created).substr(0, 19) << '\n';
  out << "ORIGINATOR = STARREF\n\n";
  out << "META_START\n";
  for (const std::string& c : s.metadata_comments) out << "COMMENT " << c << '\n';
  out << "OBJECT_NAME = " << s.object_name << '\n';
  out << "OBJECT_ID = " << s.object_id << '\n';
  out << "CENTER_NAME = " << s.center_name << '\n';
  out << "REF_FRAME_A = " << s.ref_frame_a << '\n';
  out << "REF_FRAME_B = " << s.ref_frame_b << '\n';
  out << "TIME_SYSTEM = " << absl::AsciiStrToUpper(TimeScaleName(s.time_scale)) << '\n';
  if (!attitudes.empty()) {
    out << "START_TIME = " << FormatCalendarTime(s.time_scale, attitudes.front().t) << '\n';
    out << "STOP_TIME = " << FormatCalendarTime(s.time_scale, attitudes.back().t) << '\n';
  }
  out << "ATTITUDE_TYPE = QUATERNION\n";
  out << "META_STOP\n\n";
  out << "DATA_START\n";
  std::string line;
  for (const TimedAttitude& a : attitudes) {
    const Eigen::Quaterniond q = Canonical(a.q_ab.normalized());
    line = FormatCalendarTime(s.time_scale, a.t);
    for (const double c : {q.x(), q.y(), q.z(), q.w()}) {
      line.push_back(' ');
      line += Component(c);
    }
    line.push_back('\n');
    out << line;
  }
  out << "DATA_STOP\n";
}

}  // namespace starref
