// csv_reader.h — reads the CSV files of design §9 one row at a time.
//
// A header row names the columns (any order; unknown columns are kept for callers that echo them).
// Header names are matched as written by the tools that make these files: trimmed, without
// surrounding quotes, in lower case ("QW", " \"qw\" " and "qw" are one column). The separator is
// ',' unless the header has none and uses ';' or a tab, which is then used for every row. Lines
// starting with '#' and blank lines are skipped; a UTF-8 byte order mark is skipped; fields are
// trimmed of spaces and of surrounding double quotes. A file with control bytes in its header is
// refused as not text. Errors name the file, the line and the column: "ins.csv:17:3 (lat_deg): ...".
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

  const std::vector<std::string>& header() const { return header_; }  // normalised names
  const std::string& name() const { return name_; }
  int header_line_number() const { return header_line_number_; }
  int line_number() const { return line_number_; }
  const std::string& line() const { return line_; }  // the current row's raw text
  size_t field_count() const { return fields_.size(); }
  char separator() const { return separator_; }

  // Index of a column, or nullopt when the header lacks it (`column_name` in lower case).
  std::optional<int> Column(absl::string_view column_name) const;
  // The index of a required column; the error names the file, the header's line, the missing
  // column and the columns the header does name.
  absl::StatusOr<int> RequiredColumn(absl::string_view column_name) const;

  // The text of field `column` of the current row (empty when the row is short).
  absl::string_view Field(int column) const;
  // A plain decimal number; errors name file:line:column (name) and the text.
  absl::StatusOr<double> Number(int column) const;

  // An error located at the current row and `column` ("file:line:col (name): message").
  absl::Status ErrorAt(int column, absl::string_view message) const;
  // The same, for an error status from elsewhere (keeps its code).
  absl::Status Locate(int column, const absl::Status& status) const;
  // InvalidArgument unless the current row has as many fields as the header.
  absl::Status CheckFieldCount() const;

 private:
  CsvReader(std::istream* in, std::string name) : in_(in), name_(std::move(name)) {}
  bool ReadLine();  // next non-comment, non-blank line into line_ and fields_
  void SplitLine();

  std::istream* in_;
  std::string name_;
  std::vector<std::string> header_;
  std::string line_;
  std::vector<absl::string_view> fields_;
  int line_number_ = 0;
  int header_line_number_ = 0;
  char separator_ = ',';
};

// The decimal places a number is written with, counting an exponent: "0.12345" → 5, "1.5e-3" → 4,
// "7" → 0. The resolution of the printed value is 10^-result.
int DecimalPlaces(absl::string_view number_text);

}  // namespace starref

#endif  // STARREF_FORMATS_CSV_READER_H_
