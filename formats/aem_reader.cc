#include "formats/aem_reader.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/checks.h"
#include "core/status_macros.h"
#include "formats/csv_reader.h"
#include "formats/file_util.h"

namespace starref {
namespace {

constexpr absl::string_view kByteOrderMark = "\xEF\xBB\xBF";

// A KVN text value in one spelling: upper case, runs of blanks and underscores as one '_'
// (504.0-B-2 6.8.8 makes an underscore and a blank the same).
std::string NormalizedValue(absl::string_view value) {
  std::string out;
  bool gap = false;
  for (const char c : absl::StripAsciiWhitespace(value)) {
    if (c == ' ' || c == '\t' || c == '_') {
      gap = true;
      continue;
    }
    if (gap && !out.empty()) out.push_back('_');
    gap = false;
    out.push_back(absl::ascii_toupper(static_cast<unsigned char>(c)));
  }
  return out;
}

bool IsComment(absl::string_view line) {
  return absl::StartsWithIgnoreCase(line, "COMMENT") && (line.size() == 7 || line[7] == ' ' || line[7] == '\t');
}

// "KEY = VALUE" → upper-case key and trimmed value; false when the line has no '='.
bool SplitKeyValue(absl::string_view line, std::string* key, absl::string_view* value) {
  const size_t eq = line.find('=');
  if (eq == absl::string_view::npos) return false;
  *key = absl::AsciiStrToUpper(absl::StripAsciiWhitespace(line.substr(0, eq)));
  *value = absl::StripAsciiWhitespace(line.substr(eq + 1));
  return true;
}

struct Assignment {
  std::string value;  // as written, trimmed
  int line = 0;
};

// The metadata keywords of each version (504.0-B-1 table 4-3, 504.0-B-2 table 4-3).
const std::vector<absl::string_view>& MetadataKeywords(int version_major) {
  static const std::vector<absl::string_view> v1 = {"OBJECT_NAME",          "OBJECT_ID",           "CENTER_NAME",
                                                    "REF_FRAME_A",          "REF_FRAME_B",         "ATTITUDE_DIR",
                                                    "TIME_SYSTEM",          "START_TIME",          "USEABLE_START_TIME",
                                                    "USEABLE_STOP_TIME",    "STOP_TIME",           "ATTITUDE_TYPE",
                                                    "QUATERNION_TYPE",      "EULER_ROT_SEQ",       "RATE_FRAME",
                                                    "INTERPOLATION_METHOD", "INTERPOLATION_DEGREE"};
  static const std::vector<absl::string_view> v2 = {
      "OBJECT_NAME",   "OBJECT_ID",     "CENTER_NAME",        "REF_FRAME_A",          "REF_FRAME_B",
      "TIME_SYSTEM",   "START_TIME",    "USEABLE_START_TIME", "USEABLE_STOP_TIME",    "STOP_TIME",
      "ATTITUDE_TYPE", "EULER_ROT_SEQ", "ANGVEL_FRAME",       "INTERPOLATION_METHOD", "INTERPOLATION_DEGREE"};
  return version_major == 1 ? v1 : v2;
}

// How many numbers follow the epoch for a quaternion ATTITUDE_TYPE, or 0 for another type.
int QuaternionLineValues(absl::string_view type, int version_major) {
  if (type == "QUATERNION") return 4;
  if (type == "QUATERNION/DERIVATIVE") return 8;
  if (version_major == 2 && type == "QUATERNION/ANGVEL") return 7;
  if (version_major == 1 && type == "QUATERNION/RATE") return 7;
  return 0;
}

absl::StatusOr<TimeScale> TimeSystemScale(absl::string_view value) {
  const std::string v = NormalizedValue(value);
  if (v == "UTC") return TimeScale::kUtc;
  if (v == "TAI") return TimeScale::kTai;
  if (v == "GPS") return TimeScale::kGps;
  if (v == "TT") return TimeScale::kTt;
  return absl::InvalidArgumentError("starref reads the time systems UTC, TAI, GPS and TT");
}

}  // namespace

bool IsAemFile(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  for (int n = 0; n < 1000 && std::getline(in, line); ++n) {
    absl::string_view text = line;
    if (n == 0) absl::ConsumePrefix(&text, kByteOrderMark);
    text = absl::StripAsciiWhitespace(text);
    if (text.empty()) continue;
    return absl::StartsWithIgnoreCase(text, "CCSDS_AEM_VERS");
  }
  return false;
}

std::string AemReader::Where(int line) const { return absl::StrFormat("%s:%d", path_, line); }

absl::Status AemReader::Error(int line, absl::string_view message) const {
  return absl::InvalidArgumentError(absl::StrFormat("%s: %s", Where(line), message));
}

bool AemReader::ReadLine() {
  while (std::getline(in_, raw_)) {
    ++line_number_;
    absl::string_view text = raw_;
    if (line_number_ == 1) absl::ConsumePrefix(&text, kByteOrderMark);
    line_ = absl::StripAsciiWhitespace(text);
    if (!line_.empty()) return true;
  }
  line_ = {};
  return false;
}

absl::StatusOr<std::unique_ptr<AemReader>> AemReader::Open(const std::string& path) {
  RETURN_IF_ERROR(CheckReadableFile(path));
  auto r = std::unique_ptr<AemReader>(new AemReader());
  r->path_ = path;
  r->in_.open(path);
  if (!r->in_) return absl::UnavailableError(absl::StrFormat("%s: cannot open", path));
  RETURN_IF_ERROR(r->ReadHeader());
  RETURN_IF_ERROR(r->ReadMetadata());
  RETURN_IF_ERROR(r->ExpectDataStart());
  return r;
}

absl::Status AemReader::ReadHeader() {
  if (!ReadLine()) return Error(line_number_, "empty: no CCSDS_AEM_VERS line");
  std::string key;
  absl::string_view value;
  if (!SplitKeyValue(line_, &key, &value) || key != "CCSDS_AEM_VERS") {
    return Error(line_number_, "the first line of an AEM must be CCSDS_AEM_VERS = 1.0 or 2.0");
  }
  if (value == "1.0" || value == "1") {
    version_major_ = 1;
  } else if (value == "2.0" || value == "2") {
    version_major_ = 2;
  } else {
    return Error(line_number_,
                 absl::StrFormat("CCSDS_AEM_VERS = %s; starref reads versions 1.0 and 2.0", Excerpt(value)));
  }
  static const std::vector<absl::string_view> kHeader = {"CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION"};
  while (ReadLine()) {
    if (IsComment(line_)) continue;
    if (absl::EqualsIgnoreCase(line_, "META_START")) return absl::OkStatus();
    if (!SplitKeyValue(line_, &key, &value)) {
      return Error(line_number_,
                   absl::StrFormat("\"%s\" in the header: expected KEYWORD = VALUE or META_START", Excerpt(line_)));
    }
    if (std::find(kHeader.begin(), kHeader.end(), key) == kHeader.end()) {
      return Error(line_number_, absl::StrFormat("%s is not a keyword of the AEM header (%s)", Excerpt(key),
                                                 absl::StrJoin(kHeader, ", ")));
    }
  }
  return Error(line_number_, "no META_START: the message has no segment");
}

absl::Status AemReader::ReadMetadata() {
  const int start_line = line_number_;
  absl::flat_hash_map<std::string, Assignment> kv;
  const std::vector<absl::string_view>& known = MetadataKeywords(version_major_);
  std::string key;
  absl::string_view value;
  bool stopped = false;
  while (ReadLine()) {
    if (IsComment(line_)) continue;
    if (absl::EqualsIgnoreCase(line_, "META_STOP")) {
      stopped = true;
      break;
    }
    if (!SplitKeyValue(line_, &key, &value)) {
      return Error(line_number_,
                   absl::StrFormat("\"%s\" in the metadata: expected KEYWORD = VALUE or META_STOP", Excerpt(line_)));
    }
    if (version_major_ == 2 && (key == "ATTITUDE_DIR" || key == "QUATERNION_TYPE" || key == "RATE_FRAME")) {
      return Error(line_number_,
                   absl::StrFormat("%s is not a keyword of AEM version 2.0: 504.0-B-2 removed it (the rotation is "
                                   "always REF_FRAME_A to REF_FRAME_B, the data Q1 Q2 Q3 QC). Remove it, or mark a "
                                   "file written to version 1 CCSDS_AEM_VERS = 1.0",
                                   key));
    }
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      return Error(line_number_,
                   absl::StrFormat("%s is not a metadata keyword of AEM version %d.0", Excerpt(key), version_major_));
    }
    if (value.empty()) return Error(line_number_, absl::StrFormat("%s has no value", key));
    if (kv.contains(key)) return Error(line_number_, absl::StrFormat("%s is given twice in one segment", key));
    kv[key] = Assignment{std::string(value), line_number_};
  }
  if (!stopped) return Error(start_line, "META_START without META_STOP");
  const auto required = [&](absl::string_view k) -> absl::StatusOr<const Assignment*> {
    auto it = kv.find(k);
    if (it == kv.end()) {
      return Error(line_number_, absl::StrFormat("the metadata block from line %d has no %s", start_line, k));
    }
    return &it->second;
  };
  AemSegment s;
  s.number = segment_.number + 1;
  ASSIGN_OR_RETURN(const Assignment* a, required("REF_FRAME_A"));
  s.ref_frame_a = NormalizedValue(a->value);
  s.ref_frame_a_line = a->line;
  ASSIGN_OR_RETURN(const Assignment* b, required("REF_FRAME_B"));
  s.ref_frame_b = NormalizedValue(b->value);
  ASSIGN_OR_RETURN(const Assignment* ts, required("TIME_SYSTEM"));
  absl::StatusOr<TimeScale> scale = TimeSystemScale(ts->value);
  if (!scale.ok()) {
    return Error(ts->line, absl::StrFormat("TIME_SYSTEM = %s: %s", Excerpt(ts->value), scale.status().message()));
  }
  s.time_scale = *scale;
  s.time_system_line = ts->line;
  ASSIGN_OR_RETURN(const Assignment* type, required("ATTITUDE_TYPE"));
  s.attitude_type = NormalizedValue(type->value);
  s.values_per_line = QuaternionLineValues(s.attitude_type, version_major_);
  if (s.values_per_line == 0) {
    return Error(type->line,
                 absl::StrFormat("ATTITUDE_TYPE = %s: starref reads quaternion attitudes (%s), what a star tracker "
                                 "solves for",
                                 Excerpt(type->value),
                                 version_major_ == 1 ? "QUATERNION, QUATERNION/DERIVATIVE, QUATERNION/RATE"
                                                     : "QUATERNION, QUATERNION/DERIVATIVE, QUATERNION/ANGVEL"));
  }
  if (version_major_ == 1) {
    ASSIGN_OR_RETURN(const Assignment* dir, required("ATTITUDE_DIR"));
    const std::string d = NormalizedValue(dir->value);
    if (d != "A2B" && d != "B2A") {
      return Error(dir->line, absl::StrFormat("ATTITUDE_DIR = %s; must be A2B or B2A", Excerpt(dir->value)));
    }
    s.b_to_a = d == "B2A";
    ASSIGN_OR_RETURN(const Assignment* order, required("QUATERNION_TYPE"));
    const std::string o = NormalizedValue(order->value);
    if (o != "FIRST" && o != "LAST") {
      return Error(order->line,
                   absl::StrFormat("QUATERNION_TYPE = %s; must be FIRST (QC Q1 Q2 Q3) or LAST (Q1 Q2 Q3 QC)",
                                   Excerpt(order->value)));
    }
    s.scalar_first = o == "FIRST";
  }
  for (const auto& [k, slot] :
       {std::pair{"USEABLE_START_TIME", &s.useable_start}, std::pair{"USEABLE_STOP_TIME", &s.useable_stop}}) {
    auto it = kv.find(k);
    if (it == kv.end()) continue;
    absl::StatusOr<TaiTime> t = ParseCalendarTime(s.time_scale, it->second.value, nullptr);
    if (!t.ok()) return Error(it->second.line, absl::StrFormat("%s: %s", k, t.status().message()));
    *slot = *t;
  }
  if (s.useable_start && s.useable_stop && *s.useable_stop < *s.useable_start) {
    return Error(kv["USEABLE_STOP_TIME"].line, "USEABLE_STOP_TIME is before USEABLE_START_TIME");
  }
  segment_ = std::move(s);
  last_in_segment_.reset();
  return absl::OkStatus();
}

absl::Status AemReader::ExpectDataStart() {
  while (ReadLine()) {
    if (IsComment(line_)) continue;
    if (absl::EqualsIgnoreCase(line_, "DATA_START")) {
      in_data_ = true;
      return absl::OkStatus();
    }
    return Error(line_number_, absl::StrFormat("\"%s\": expected DATA_START after META_STOP", Excerpt(line_)));
  }
  return Error(line_number_, "the message ends after META_STOP, before DATA_START");
}

absl::StatusOr<std::optional<AemAttitude>> AemReader::Next(Warnings* warnings) {
  while (!at_end_) {
    if (!ReadLine()) {
      if (in_data_) return Error(line_number_, "the message ends inside a data block, without DATA_STOP");
      at_end_ = true;
      break;
    }
    if (IsComment(line_)) continue;
    if (!in_data_) {
      if (!absl::EqualsIgnoreCase(line_, "META_START")) {
        return Error(line_number_,
                     absl::StrFormat("\"%s\" after DATA_STOP: expected META_START or the end", Excerpt(line_)));
      }
      RETURN_IF_ERROR(ReadMetadata());
      RETURN_IF_ERROR(ExpectDataStart());
      return Next(warnings);
    }
    if (absl::EqualsIgnoreCase(line_, "DATA_STOP")) {
      in_data_ = false;
      continue;
    }
    std::vector<absl::string_view> fields = absl::StrSplit(line_, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (static_cast<int>(fields.size()) != segment_.values_per_line + 1) {
      return Error(line_number_, absl::StrFormat("%d values after the epoch; ATTITUDE_TYPE = %s has %d",
                                                 static_cast<int>(fields.size()) - 1, segment_.attitude_type,
                                                 segment_.values_per_line));
    }
    absl::StatusOr<TaiTime> t = ParseCalendarTime(segment_.time_scale, fields[0], warnings);
    if (!t.ok()) return Error(line_number_, t.status().message());
    if (last_in_segment_ && *t <= *last_in_segment_) {
      return Error(line_number_, absl::StrFormat("epoch %s is not after that of line %d; the data lines of a segment "
                                                 "must be in strictly increasing time",
                                                 Excerpt(fields[0]), last_in_segment_line_));
    }
    last_in_segment_ = *t;
    last_in_segment_line_ = line_number_;
    std::array<double, 4> printed;  // in the line's order
    int fewest = 99;
    for (int k = 0; k < 4; ++k) {
      const absl::string_view text = fields[k + 1];
      if (!absl::SimpleAtod(text, &printed[k]) || !std::isfinite(printed[k])) {
        return Error(line_number_,
                     absl::StrFormat("quaternion component %d = \"%s\" is not a finite number", k + 1, Excerpt(text)));
      }
      fewest = std::min(fewest, DecimalPlaces(text));
    }
    if ((segment_.useable_start && *t < *segment_.useable_start) ||
        (segment_.useable_stop && *t > *segment_.useable_stop)) {
      continue;
    }
    if (last_returned_ && *t <= *last_returned_) {
      if (skipped_at_boundary_++ == 0 && warnings != nullptr) {
        warnings->Add(absl::StrFormat("%s: a row of segment %d at or before the last row used from the segment "
                                      "before was not used",
                                      path_, segment_.number),
                      *t);
      }
      continue;
    }
    AemAttitude a;
    a.t = *t;
    a.line = line_number_;
    a.fewest_decimals = fewest;
    // Hamilton [w, x, y, z] of the rotation A to B.
    a.q_ab_wxyz =
        segment_.scalar_first ? printed : std::array<double, 4>{printed[3], printed[0], printed[1], printed[2]};
    if (segment_.b_to_a) {
      for (int k = 1; k < 4; ++k) a.q_ab_wxyz[k] = -a.q_ab_wxyz[k];
    }
    last_returned_ = *t;
    return std::optional<AemAttitude>(a);
  }
  return std::optional<AemAttitude>();
}

absl::StatusOr<TimeScale> AemFileTimeScale(const std::string& path, std::optional<TimeScale> explicitly_given,
                                           absl::string_view flag) {
  ASSIGN_OR_RETURN(const std::unique_ptr<AemReader> aem, AemReader::Open(path));
  const AemSegment& s = aem->segment();
  if (explicitly_given && *explicitly_given != s.time_scale) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: TIME_SYSTEM = %s, but %s %s was given: an AEM's epochs are in its own TIME_SYSTEM; drop %s",
        aem->Where(s.time_system_line), absl::AsciiStrToUpper(TimeScaleName(s.time_scale)), flag,
        TimeScaleName(*explicitly_given), flag));
  }
  return s.time_scale;
}

}  // namespace starref
