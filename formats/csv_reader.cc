#include "formats/csv_reader.h"

#include <cmath>
#include <string>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/checks.h"

namespace starref {
namespace {

constexpr absl::string_view kUtf8ByteOrderMark = "\xEF\xBB\xBF";

absl::string_view Unquoted(absl::string_view text) {
  text = absl::StripAsciiWhitespace(text);
  if (text.size() >= 2 &&
      ((text.front() == '"' && text.back() == '"') || (text.front() == '\'' && text.back() == '\''))) {
    text = absl::StripAsciiWhitespace(text.substr(1, text.size() - 2));
  }
  return text;
}

std::string SeparatorName(char separator) { return separator == '\t' ? "a tab" : absl::StrFormat("'%c'", separator); }

// The first byte of `line` that no UTF-8 text has (NUL and the other C0 controls but tab, DEL,
// and bytes that do not form UTF-8), or npos.
size_t FirstNonTextByte(absl::string_view line) {
  for (size_t i = 0; i < line.size();) {
    const unsigned char c = static_cast<unsigned char>(line[i]);
    if ((c < 0x20 && c != '\t') || c == 0x7f) return i;
    const size_t length = c < 0x80 ? 1 : (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3 : (c & 0xf8) == 0xf0 ? 4 : 0;
    if (length == 0 || (length == 2 && c < 0xc2) || i + length > line.size()) return i;
    for (size_t k = 1; k < length; ++k) {
      if ((static_cast<unsigned char>(line[i + k]) & 0xc0) != 0x80) return i;
    }
    i += length;
  }
  return absl::string_view::npos;
}

}  // namespace

absl::StatusOr<CsvReader> CsvReader::Open(std::istream* in, std::string name) {
  CsvReader reader(in, std::move(name));
  if (!reader.ReadLine()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the file is empty (expected a header row naming the columns)", reader.name_));
  }
  reader.header_line_number_ = reader.line_number_;
  if (absl::StartsWith(reader.line_, "\xFF\xFE") || absl::StartsWith(reader.line_, "\xFE\xFF")) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the file is UTF-16 text; save it as UTF-8 (or plain ASCII) CSV", reader.name_));
  }
  if (const size_t bad = FirstNonTextByte(reader.line_); bad != absl::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d: not a CSV text file (byte 0x%02x at column %d of what should be the header row)",
                        reader.name_, reader.line_number_, static_cast<unsigned char>(reader.line_[bad]), bad + 1));
  }
  if (!absl::StrContains(reader.line_, ',')) {
    for (const char candidate : {';', '\t'}) {
      if (absl::StrContains(reader.line_, candidate)) {
        reader.separator_ = candidate;
        reader.SplitLine();
        break;
      }
    }
  }
  for (absl::string_view f : reader.fields_) {
    std::string column = absl::AsciiStrToLower(Unquoted(f));
    if (column.empty()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:%d: the header has an empty column name", reader.name_, reader.line_number_));
    }
    for (const std::string& seen : reader.header_) {
      if (seen == column) {
        return absl::InvalidArgumentError(absl::StrFormat("%s:%d: column \"%s\" appears twice in the header",
                                                          reader.name_, reader.line_number_, Excerpt(column)));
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
    if (line_number_ == 1 && absl::StartsWith(line_, kUtf8ByteOrderMark)) line_.erase(0, kUtf8ByteOrderMark.size());
    if (!line_.empty() && line_.back() == '\r') line_.pop_back();
    const absl::string_view trimmed = absl::StripAsciiWhitespace(line_);
    if (trimmed.empty() || trimmed.front() == '#') continue;
    SplitLine();
    return true;
  }
  return false;
}

void CsvReader::SplitLine() {
  fields_.clear();
  for (absl::string_view f : absl::StrSplit(line_, separator_)) {
    f = absl::StripAsciiWhitespace(f);
    if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = absl::StripAsciiWhitespace(f.substr(1, f.size() - 2));
    fields_.push_back(f);
  }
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
  std::string named = absl::StrJoin(header_, ", ");
  if (separator_ != ',') absl::StrAppend(&named, "; separated by ", SeparatorName(separator_));
  return absl::InvalidArgumentError(absl::StrFormat("%s:%d: missing column \"%s\" (the header names: %s)", name_,
                                                    header_line_number_, column_name, Excerpt(named)));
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
    const bool decimal_comma = separator_ != ',' && absl::StrContains(text, ',');
    return ErrorAt(column,
                   absl::StrFormat("\"%s\" is not a number%s", Excerpt(text),
                                   decimal_comma ? " (a decimal comma? numbers are written with a point)" : ""));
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

absl::Status CsvReader::CheckFieldCount() const {
  if (fields_.size() == header_.size()) return absl::OkStatus();
  return ErrorAt(static_cast<int>(std::min(fields_.size(), header_.size())) - 1,
                 absl::StrFormat("the row has %d fields; the header has %d (line %d; fields separated by %s)",
                                 fields_.size(), header_.size(), header_line_number_, SeparatorName(separator_)));
}

int DecimalPlaces(absl::string_view text) {
  text = absl::StripAsciiWhitespace(text);
  int exponent = 0;
  if (const size_t e = text.find_first_of("eE"); e != absl::string_view::npos) {
    if (!absl::SimpleAtoi(text.substr(e + 1), &exponent)) exponent = 0;
    text = text.substr(0, e);
  }
  int decimals = 0;
  if (const size_t point = text.find('.'); point != absl::string_view::npos) {
    decimals = static_cast<int>(text.size() - point - 1);
  }
  return decimals - exponent;
}

}  // namespace starref
