// csv_reader.h — reads the CSV files of design §9 one row at a time.
//
// A header row names the columns (any order; unknown columns are kept for callers that echo them);
// lines starting with '#' and blank lines are skipped; fields are trimmed of spaces; no quoting.
// Errors name the file, the line and the column: "ins.csv:17:3 (lat_deg): ...".
#ifndef STARREF_FORMATS_CSV_READER_H_
#define STARREF_FORMATS_CSV_READER_H_

#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

class CsvReader {
 public:
  // Reads the header from `in`, which must outlive the reader. `name` labels messages.
  static absl::StatusOr<CsvReader> Open(std::istream* in, std::string name);

  // Advances to the next data row; false at the end of the input.
  bool Next();

  const std::vector<std::string>& header() const { return header_; }
  const std::string& name() const { return name_; }
  int line_number() const { return line_number_; }
  const std::string& line() const { return line_; }  // the current row's raw text
  size_t field_count() const { return fields_.size(); }

  // Index of a column, or nullopt when the header lacks it.
  std::optional<int> Column(absl::string_view column_name) const;
  // The index of a required column; error names the file and the missing column.
  absl::StatusOr<int> RequiredColumn(absl::string_view column_name) const;

  // The text of field `column` of the current row (empty when the row is short).
  absl::string_view Field(int column) const;
  // A plain decimal number; errors name file:line:column (name) and the text.
  absl::StatusOr<double> Number(int column) const;

  // An error located at the current row and `column` ("file:line:col (name): message").
  absl::Status ErrorAt(int column, absl::string_view message) const;
  // The same, for an error status from elsewhere (keeps its code).
  absl::Status Locate(int column, const absl::Status& status) const;

 private:
  CsvReader(std::istream* in, std::string name) : in_(in), name_(std::move(name)) {}
  bool ReadLine();  // next non-comment, non-blank line into line_ and fields_

  std::istream* in_;
  std::string name_;
  std::vector<std::string> header_;
  std::string line_;
  std::vector<absl::string_view> fields_;
  int line_number_ = 0;
};

}  // namespace starref

#endif  // STARREF_FORMATS_CSV_READER_H_
