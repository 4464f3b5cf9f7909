#include "formats/json_columns.h"

#include <array>
#include <charconv>

#include "absl/strings/str_format.h"
#include "core/version.h"

namespace starref {

void AppendShortestNumber(double v, std::string* out) {
  std::array<char, 32> buf;
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out->append(buf.data(), end);
}

void AppendCsvNumber(double v, std::string* out) {
  out->push_back(',');
  AppendShortestNumber(v, out);
}

std::string JsonString(absl::string_view text) {
  std::string s = "\"";
  for (const char c : text) {
    if (c == '"' || c == '\\') {
      s.push_back('\\');
      s.push_back(c);
    } else if (static_cast<unsigned char>(c) < 0x20) {
      s += absl::StrFormat("\\u%04x", static_cast<int>(c));
    } else {
      s.push_back(c);
    }
  }
  s.push_back('"');
  return s;
}

std::string SampleTimeText(TaiTime t, TimeScale scale) {
  if (scale == TimeScale::kUtc) return FormatIsoUtc(t);
  absl::StatusOr<int64_t> ns = FromTai(scale, t, nullptr);
  return ns.ok() ? FormatDecimalSeconds(*ns) : FormatIsoUtc(t);
}

void AppendJsonTime(TaiTime t, TimeScale scale, std::string* out) {
  const std::string text = SampleTimeText(t, scale);
  *out += scale == TimeScale::kUtc ? JsonString(text) : text;
}

void WriteJsonColumns(std::ostream& out, TimeScale scale,
                      const std::vector<std::pair<std::string, std::string>>& fields, size_t rows,
                      const std::vector<JsonColumn>& columns) {
  out << "{\"written_by\": " << JsonString(kVersionLine) << ", \"time_scale\": " << JsonString(TimeScaleName(scale));
  for (const auto& [name, json] : fields) out << ", " << JsonString(name) << ": " << json;
  out << ", \"rows\": " << rows << ", \"columns\": {";
  std::string line;
  for (size_t c = 0; c < columns.size(); ++c) {
    out << (c == 0 ? "\n" : ",\n") << JsonString(columns[c].name) << ": [";
    for (size_t i = 0; i < rows; ++i) {
      line.clear();
      if (i > 0) line.push_back(',');
      columns[c].append(i, &line);
      out << line;
    }
    out << "]";
  }
  out << "\n}}\n";
}

}  // namespace starref
