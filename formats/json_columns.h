// json_columns.h — a table as JSON columns, what --errors-out F.json and --reference-out F.json
// write: {"written_by": "starref 0.1.0", "time_scale": "gps", …, "columns": {"time": [...], …}}.
// pandas.DataFrame(doc["columns"]) and numpy read it as it is. Also the text of the values every
// file starref writes shares with it: numbers in their shortest exact form, sample times.
#ifndef STARREF_FORMATS_JSON_COLUMNS_H_
#define STARREF_FORMATS_JSON_COLUMNS_H_

#include <functional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/string_view.h"
#include "core/time.h"

namespace starref {

// One column: its name and how to append row i's value as JSON text.
struct JsonColumn {
  std::string name;
  std::function<void(size_t row, std::string* out)> append;
};

// Writes the document: "written_by", "time_scale", then `fields` (name, JSON text), then the
// columns of `rows` rows each.
void WriteJsonColumns(std::ostream& out, TimeScale scale,
                      const std::vector<std::pair<std::string, std::string>>& fields, size_t rows,
                      const std::vector<JsonColumn>& columns);

// The shortest text that reads back to the same double (a JSON number, a CSV field).
void AppendShortestNumber(double v, std::string* out);
// The same after a comma, for a CSV row.
void AppendCsvNumber(double v, std::string* out);
// A quoted, escaped JSON string.
std::string JsonString(absl::string_view text);

// A sample time as starref's files write it on `scale`: decimal seconds since the scale's epoch,
// or for UTC an ISO 8601 string.
std::string SampleTimeText(TaiTime t, TimeScale scale);
// The same as a JSON value: a number, or for UTC a string.
void AppendJsonTime(TaiTime t, TimeScale scale, std::string* out);

}  // namespace starref

#endif  // STARREF_FORMATS_JSON_COLUMNS_H_
