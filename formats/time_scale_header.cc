#include "formats/time_scale_header.h"

#include <fstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/strip.h"
#include "core/status_macros.h"
#include "core/version.h"

namespace starref {

std::string TimeScaleComment(TimeScale scale) { return absl::StrFormat("# time_scale: %s", TimeScaleName(scale)); }

std::string CsvPreamble(TimeScale scale) {
  return absl::StrFormat("%s\n# written_by: %s", TimeScaleComment(scale), kVersionLine);
}

std::optional<DeclaredLine> DeclaredValue(const std::string& path, absl::string_view key) {
  std::ifstream in(path);
  if (!in) return std::nullopt;  // the reader names what is wrong with the file
  std::string line;
  for (int number = 1; number <= 100 && std::getline(in, line); ++number) {
    absl::string_view text = absl::StripAsciiWhitespace(line);
    if (number == 1) absl::ConsumePrefix(&text, "\xEF\xBB\xBF");  // a UTF-8 byte order mark
    if (text.empty()) continue;
    if (!absl::ConsumePrefix(&text, "#")) break;  // the header: no declaration before it
    text = absl::StripLeadingAsciiWhitespace(text);
    if (!absl::StartsWithIgnoreCase(text, key)) continue;
    text.remove_prefix(key.size());
    text = absl::StripLeadingAsciiWhitespace(text);
    if (!absl::ConsumePrefix(&text, ":") && !absl::ConsumePrefix(&text, "=")) continue;
    return DeclaredLine{std::string(absl::StripAsciiWhitespace(text)), number};
  }
  return std::nullopt;
}

absl::StatusOr<std::optional<TimeScale>> DeclaredTimeScale(const std::string& path) {
  const std::optional<DeclaredLine> declared = DeclaredValue(path, "time_scale");
  if (!declared) return std::optional<TimeScale>();
  absl::StatusOr<TimeScale> scale = ParseTimeScale(declared->value);
  if (!scale.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s:%d: time_scale \"%s\" is not gps, tai, utc or tt", path,
                                                      declared->line, declared->value));
  }
  return std::optional<TimeScale>(*scale);
}

absl::StatusOr<TimeScale> FileTimeScale(const std::string& path, std::optional<TimeScale> given,
                                        absl::string_view given_by) {
  ASSIGN_OR_RETURN(const std::optional<TimeScale> declared, DeclaredTimeScale(path));
  if (declared && given && *declared != *given) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s declares \"# time_scale: %s\", but %s %s was given: drop %s, or correct the file's declaration", path,
        TimeScaleName(*declared), given_by, TimeScaleName(*given), given_by));
  }
  if (declared) return *declared;
  return given.value_or(TimeScale::kGps);
}

}  // namespace starref
