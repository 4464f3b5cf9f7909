// Tests of client/csv_reader: header, comments, any column order, located errors.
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

}  // namespace
}  // namespace starref
