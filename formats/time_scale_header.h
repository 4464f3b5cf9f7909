// time_scale_header.h — a CSV file says in which time scale its times are, in a comment line
// before its header: "# time_scale: gps" (or utc, tai, tt). Every CSV starref writes carries
// one, and a "# written_by: starref VERSION" line; a file that declares its scale is read in it, and a command-line
// scale that contradicts it is refused (a POSIX UTC log read as GPS lands ten years later and fits nothing).
#ifndef STARREF_FORMATS_TIME_SCALE_HEADER_H_
#define STARREF_FORMATS_TIME_SCALE_HEADER_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/time.h"

namespace starref {

// "# time_scale: gps"
std::string TimeScaleComment(TimeScale scale);

// The comment lines every CSV starref writes starts with, without a final newline:
// "# time_scale: gps\n# written_by: starref 0.1.0".
std::string CsvPreamble(TimeScale scale);

// The value of a "# KEY: VALUE" (or "KEY = VALUE") comment line before `path`'s header, if any,
// and its line number; `key` is matched case-insensitively.
struct DeclaredLine {
  std::string value;
  int line = 0;
};
std::optional<DeclaredLine> DeclaredValue(const std::string& path, absl::string_view key);

// What `path` declares among the comment lines before its header, if anything; an unknown scale
// is an error naming the file and line.
absl::StatusOr<std::optional<TimeScale>> DeclaredTimeScale(const std::string& path);

// The scale to read `path` in: what it declares, else `given`, else GPS. A declaration that
// contradicts `given` (set by the option `given_by`) is refused, naming both.
absl::StatusOr<TimeScale> FileTimeScale(const std::string& path, std::optional<TimeScale> given,
                                        absl::string_view given_by);

}  // namespace starref

#endif  // STARREF_FORMATS_TIME_SCALE_HEADER_H_
