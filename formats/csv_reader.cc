#include "formats/csv_reader.h"

#include <cmath>
#include <string>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/checks.h"

namespace starref {

absl::StatusOr<CsvReader> CsvReader::Open(std::istream* in, std::string name) {
  CsvReader reader(in, std::move(name));
  if (!reader.ReadLine()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the file is empty (expected a header row naming the columns)", reader.name_));
  }
  for (absl::string_view f : reader.fields_) {
    std::string column(f);
    if (column.empty()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:%d: the header has an empty column name", reader.name_, reader.line_number_));
    }
    for (const std::string& seen : reader.header_) {
      if (seen == column) {
        return absl::InvalidArgumentError(absl::StrFormat("%s:%d: column \"%s\" appears twice in the header",
                                                          reader.name_, reader.line_number_, column));
      }
    }
    reader.header_.push_back(std::move(column));
  }
  reader.fields_.clear();  // views into the header line; a moved reader must not keep them
  return reader;
}

bool CsvReader::ReadLine() {
  while (std::getline(*in_, line_)) {
    ++line_number_;
    if (!line_.empty() && line_.back() == '\r') line_.pop_back();
    const absl::string_view trimmed = absl::StripAsciiWhitespace(line_);
    if (trimmed.empty() || trimmed.front() == '#') continue;
    fields_.clear();
    for (absl::string_view f : absl::StrSplit(line_, ',')) {
      fields_.push_back(absl::StripAsciiWhitespace(f));
    }
    return true;
  }
  return false;
}

bool CsvReader::Next() { return ReadLine(); }

std::optional<int> CsvReader::Column(absl::string_view column_name) const {
  for (size_t i = 0; i < header_.size(); ++i) {
    if (header_[i] == column_name) return static_cast<int>(i);
  }
  return std::nullopt;
}

absl::StatusOr<int> CsvReader::RequiredColumn(absl::string_view column_name) const {
  if (std::optional<int> c = Column(column_name)) return *c;
  return absl::InvalidArgumentError(absl::StrFormat("%s:1: missing column \"%s\"", name_, column_name));
}

absl::string_view CsvReader::Field(int column) const {
  if (column < 0 || static_cast<size_t>(column) >= fields_.size()) return {};
  return fields_[column];
}

absl::StatusOr<double> CsvReader::Number(int column) const {
  const absl::string_view text = Field(column);
  if (text.empty()) return ErrorAt(column, "empty field; expected a number");
  double value = 0;
  // SimpleAtod accepts "nan" and "inf": those are refused by name, never turned into numbers.
  if (!absl::SimpleAtod(text, &value)) {
    return ErrorAt(column, absl::StrFormat("\"%s\" is not a number", Excerpt(text)));
  }
  if (!std::isfinite(value)) {
    return ErrorAt(column, absl::StrFormat("\"%s\" is not a finite number", Excerpt(text)));
  }
  return value;
}

absl::Status CsvReader::ErrorAt(int column, absl::string_view message) const {
  return Locate(column, absl::InvalidArgumentError(message));
}

absl::Status CsvReader::Locate(int column, const absl::Status& status) const {
  const std::string column_name = column >= 0 && static_cast<size_t>(column) < header_.size() ? header_[column] : "?";
  return absl::Status(status.code(), absl::StrFormat("%s:%d:%d (%s): %s", name_, line_number_, column + 1, column_name,
                                                     status.message()));
}

}  // namespace starref
