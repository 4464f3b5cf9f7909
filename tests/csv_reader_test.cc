// Tests of formats/csv_reader: header, comments, any column order, the spellings other tools write
// (byte order mark, case, quotes, separators), located errors.
#include "formats/csv_reader.h"

#include <sstream>

#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

TEST(CsvReader, ReadsColumnsInAnyOrderSkippingCommentsAndBlankLines) {
  std::istringstream in(
      "# made by hand\n"
      "qw, time ,extra\r\n"
      "\n"
      "1.0,12.5,x\n"
      "# a comment between rows\n"
      "0.5 , 13 ,y\n");
  absl::StatusOr<CsvReader> csv = CsvReader::Open(&in, "f.csv");
  ASSERT_THAT(csv, IsOk());
  EXPECT_EQ(csv->header(), (std::vector<std::string>{"qw", "time", "extra"}));
  const int time = *csv->RequiredColumn("time");
  ASSERT_TRUE(csv->Next());
  EXPECT_EQ(csv->line_number(), 4);
  EXPECT_EQ(*csv->Number(time), 12.5);
  ASSERT_TRUE(csv->Next());
  EXPECT_EQ(csv->line_number(), 6);
  EXPECT_EQ(*csv->Number(*csv->Column("qw")), 0.5);
  EXPECT_EQ(csv->Field(*csv->Column("extra")), "y");
  EXPECT_FALSE(csv->Next());
}

TEST(CsvReader, ErrorsNameFileLineAndColumn) {
  std::istringstream in("time,lat_deg\n1,nan\n2,abc\n3,\n");
  CsvReader csv = *CsvReader::Open(&in, "ins.csv");
  ASSERT_TRUE(csv.Next());
  EXPECT_THAT(csv.Number(1), StatusIs(absl::StatusCode::kInvalidArgument,
                                      HasSubstr("ins.csv:2:2 (lat_deg): \"nan\" is not a finite number")));
  ASSERT_TRUE(csv.Next());
  EXPECT_THAT(csv.Number(1), StatusIs(absl::StatusCode::kInvalidArgument,
                                      HasSubstr("ins.csv:3:2 (lat_deg): \"abc\" is not a number")));
  ASSERT_TRUE(csv.Next());
  EXPECT_THAT(csv.Number(1),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("ins.csv:4:2 (lat_deg): empty field")));
  EXPECT_THAT(csv.RequiredColumn("alt_m"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("ins.csv:1: missing column \"alt_m\"")));
}

TEST(CsvReader, RefusesEmptyFilesAndBadHeaders) {
  std::istringstream empty("# only a comment\n\n");
  EXPECT_THAT(CsvReader::Open(&empty, "e.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("e.csv: the file is empty")));
  std::istringstream twice("time,time\n");
  EXPECT_THAT(CsvReader::Open(&twice, "t.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("appears twice")));
  std::istringstream blank("time,,qw\n");
  EXPECT_THAT(CsvReader::Open(&blank, "b.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("empty column name")));
}

TEST(CsvReader, ReadsHeadersAsOtherToolsWriteThem) {
  // Excel's CSV UTF-8: a byte order mark (here before a comment line), capitals, quotes, CRLF.
  std::istringstream excel(
      "\xEF\xBB\xBF# exported\r\n"
      "\"TIME\", \"Qw\" ,'qx'\r\n"
      "\"12.5\",1,0\r\n");
  absl::StatusOr<CsvReader> csv = CsvReader::Open(&excel, "x.csv");
  ASSERT_THAT(csv, IsOk());
  EXPECT_EQ(csv->header(), (std::vector<std::string>{"time", "qw", "qx"}));
  EXPECT_EQ(csv->header_line_number(), 2);
  ASSERT_TRUE(csv->Next());
  EXPECT_EQ(*csv->Number(0), 12.5);  // a quoted number is the number

  std::istringstream bom_header("\xEF\xBB\xBFtime,qw\n1,1\n");
  csv = CsvReader::Open(&bom_header, "b.csv");
  ASSERT_THAT(csv, IsOk());
  EXPECT_EQ(csv->header()[0], "time");

  // Two spellings of one column are one column, named twice.
  std::istringstream twice("time,TIME\n");
  EXPECT_THAT(CsvReader::Open(&twice, "t.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("t.csv:1: column \"time\" appears twice")));
}

TEST(CsvReader, UsesASemicolonOrTabSeparatorTheHeaderUsesAndNamesIt) {
  std::istringstream semicolon("time;qw;qx\n1.5;1;0\n2,5;1;0\n");
  absl::StatusOr<CsvReader> csv = CsvReader::Open(&semicolon, "s.csv");
  ASSERT_THAT(csv, IsOk());
  EXPECT_EQ(csv->separator(), ';');
  EXPECT_EQ(csv->header(), (std::vector<std::string>{"time", "qw", "qx"}));
  ASSERT_TRUE(csv->Next());
  EXPECT_EQ(*csv->Number(0), 1.5);
  ASSERT_TRUE(csv->Next());
  EXPECT_THAT(csv->Number(0), StatusIs(absl::StatusCode::kInvalidArgument,
                                       HasSubstr("s.csv:3:1 (time): \"2,5\" is not a number (a decimal comma?")));
  EXPECT_THAT(csv->RequiredColumn("qz"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("s.csv:1: missing column \"qz\" (the header names: time, qw, qx; separated by ';')")));

  std::istringstream tab("time\tqw\n1\t1\n1\n");
  csv = CsvReader::Open(&tab, "t.tsv");
  ASSERT_THAT(csv, IsOk());
  EXPECT_EQ(csv->separator(), '\t');
  ASSERT_TRUE(csv->Next());
  EXPECT_EQ(csv->field_count(), 2u);
  EXPECT_THAT(csv->CheckFieldCount(), IsOk());
  ASSERT_TRUE(csv->Next());
  EXPECT_THAT(csv->CheckFieldCount(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("t.tsv:3:1 (time): the row has 1 fields; the header has 2 (line 1; fields separated "
                                 "by a tab)")));
}

TEST(CsvReader, NamesTheHeadersRealLineAndRefusesABinaryFile) {
  std::istringstream late("# a\n# b\n\ntime,qw\n1,1\n");
  CsvReader csv = *CsvReader::Open(&late, "late.csv");
  EXPECT_THAT(csv.RequiredColumn("qx"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("late.csv:4: missing column \"qx\"")));

  std::istringstream binary(std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  EXPECT_THAT(
      CsvReader::Open(&binary, "img.csv"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("img.csv:1: not a CSV text file (byte 0x89 at column 1")));
  std::istringstream utf16(std::string("\xFF\xFEt\0i\0m\0e\0", 10));
  EXPECT_THAT(
      CsvReader::Open(&utf16, "u.csv"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("u.csv: the file is UTF-16 text; save it as UTF-8")));
  std::istringstream accented("time,qw,commentaire_é\n");  // UTF-8 beyond ASCII is text
  EXPECT_THAT(CsvReader::Open(&accented, "a.csv"), IsOk());
}

TEST(DecimalPlaces, CountsTheDigitsAfterThePointAndTheExponent) {
  EXPECT_EQ(DecimalPlaces("0.12345"), 5);
  EXPECT_EQ(DecimalPlaces("-0.70711"), 5);
  EXPECT_EQ(DecimalPlaces("1"), 0);
  EXPECT_EQ(DecimalPlaces("1."), 0);
  EXPECT_EQ(DecimalPlaces("1.5e-3"), 4);  // 0.0015
  EXPECT_EQ(DecimalPlaces("25E-1"), 1);   // 2.5
  EXPECT_EQ(DecimalPlaces("1.25e2"), 0);  // 125
}

}  // namespace
}  // namespace starref
