// End-to-end tests of `starref convert` (design §9): the real binary on real files.
#include <fstream>
#include <sstream>

#include "core/rotation.h"
#include "core/units.h"
#include "formats/csv_reader.h"
#include "gtest/gtest.h"
#include "tests/cli_runner.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::CliResult;
using ::starref::testing::kReferenceToleranceMas;
using ::starref::testing::RotationNear;
using ::starref::testing::RunCli;
using ::starref::testing::ScratchDir;
using ::starref::testing::StarrefBinary;
using ::starref::testing::WriteWholeFile;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;

const std::string kDataDir = STARREF_TEST_DATA_DIR;
// The CSV carries shortest round-trip doubles, so only the frame chain's rounding (~1e-15 rad,
// 2e-10″) separates the angle between the two runs' rotations from the size printed beside it.
constexpr double kAberrationSizeToleranceArcsec = 1e-6;

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int Col(const std::string& name) const {
    for (size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
  double Num(size_t row, const std::string& name) const { return std::stod(rows[row][Col(name)]); }
  Eigen::Quaterniond Quat(size_t row, const std::string& prefix) const {
    return {Num(row, prefix + "w"), Num(row, prefix + "x"), Num(row, prefix + "y"), Num(row, prefix + "z")};
  }
};

Table ParseCsv(const std::string& text) {
  std::istringstream in(text);
  CsvReader csv = *CsvReader::Open(&in, "output");
  Table t{csv.header(), {}};
  while (csv.Next()) {
    std::vector<std::string> row;
    for (size_t i = 0; i < csv.field_count(); ++i) row.emplace_back(csv.Field(static_cast<int>(i)));
    t.rows.push_back(row);
  }
  return t;
}

// The reference vectors rewritten as a convert input: ISO UTC time, position, per-row EOP, and a
// star-tracker attitude q_is (a fixed rotation, given with a negative scalar on odd rows).
std::string VectorsAsConvertInput(Table* reference) {
  std::ifstream in(kDataDir + "/frames/vectors.csv");
  std::stringstream s;
  s << in.rdbuf();
  *reference = ParseCsv(s.str());
  std::string out =
      "# from tests/data/frames/vectors.csv\ntime,lat_deg,lon_deg,alt_m,dut1_s,xp_arcsec,yp_arcsec,qw,qx,qy,qz\n";
  const Eigen::Quaterniond q_is = Eigen::Quaterniond(0.3, -0.5, 0.7, 0.4).normalized();
  for (size_t i = 0; i < reference->rows.size(); ++i) {
    const double sign = i % 2 ? -1 : 1;
    const auto& r = reference->rows[i];
    out += absl::StrFormat("%s,%s,%s,%s,%s,%s,%s,%.17g,%.17g,%.17g,%.17g\n", r[reference->Col("utc_iso")],
                           r[reference->Col("lat_deg")], r[reference->Col("lon_deg")], r[reference->Col("alt_m")],
                           r[reference->Col("dut1_s")], r[reference->Col("xp_arcsec")], r[reference->Col("yp_arcsec")],
                           sign * q_is.w(), sign * q_is.x(), sign * q_is.y(), sign * q_is.z());
  }
  return out;
}

TEST(ConvertCli, ReproducesTheReferenceVectorsThroughFiles) {
  const std::string dir = ScratchDir("convert_reference");
  Table reference;
  WriteWholeFile(dir + "/in.csv", VectorsAsConvertInput(&reference));
  const Eigen::Quaterniond q_is = Eigen::Quaterniond(0.3, -0.5, 0.7, 0.4).normalized();
  for (const auto& [model, column] : {std::pair{"iau2006", "qb_"}, {"paper", "qa_"}}) {
    SCOPED_TRACE(model);
    const CliResult r = RunCli(
        dir, StarrefBinary(),
        {"convert", "--in", dir + "/in.csv", "--out", dir + "/out.csv", "--time-scale", "utc", "--frame-model", model});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // Per-row EOP everywhere; the only warning is ERFA's for the rows from 2027 to 2030.
    ASSERT_EQ(r.ErrLines().size(), 1u) << r.err;
    EXPECT_THAT(r.ErrLines()[0], HasSubstr("warning: ERFA's leap-second table is not known to be valid"));
    const Table out = ParseCsv(testing::ReadWholeFile(dir + "/out.csv"));
    ASSERT_EQ(out.rows.size(), reference.rows.size());
    EXPECT_THAT(out.header, ElementsAre("time", "lat_deg", "lon_deg", "alt_m", "dut1_s", "xp_arcsec", "yp_arcsec", "qw",
                                        "qx", "qy", "qz", "ni_qw", "ni_qx", "ni_qy", "ni_qz", "ns_qw", "ns_qx", "ns_qy",
                                        "ns_qz", "roll_deg", "pitch_deg", "yaw_deg"));
    for (size_t i = 0; i < out.rows.size(); ++i) {
      const Eigen::Quaterniond q_ni = out.Quat(i, "ni_q");
      const Eigen::Quaterniond q_ns = out.Quat(i, "ns_q");
      EXPECT_GE(q_ni.w(), 0);
      EXPECT_GE(q_ns.w(), 0);
      EXPECT_THAT(q_ni, RotationNear(reference.Quat(i, column), kReferenceToleranceMas * kMasToRad)) << i;
      EXPECT_THAT(q_ns, RotationNear(reference.Quat(i, column) * q_is, kReferenceToleranceMas * kMasToRad)) << i;
      const Eigen::Quaterniond from_euler = QuaternionFromEuler(
          {out.Num(i, "roll_deg") * kDegToRad, out.Num(i, "pitch_deg") * kDegToRad, out.Num(i, "yaw_deg") * kDegToRad});
      EXPECT_THAT(from_euler, RotationNear(q_ns, 1e-12)) << i;
      // The input columns are echoed as given.
      EXPECT_EQ(out.rows[i][0], reference.rows[i][reference.Col("utc_iso")]);
    }
  }
}

TEST(ConvertCli, UsesTheEopTableAndWarnsWithoutOne) {
  const std::string dir = ScratchDir("convert_eop");
  // GPS 1250366418.5 s = 2019-08-20T20:00:00.5 UTC, inside the shipped C04 excerpt.
  WriteWholeFile(dir + "/in.csv", "time,lat_deg,lon_deg,alt_m\n1250366418.5,34.2,108.9,4000\n");
  const CliResult with_table = RunCli(
      dir, StarrefBinary(), {"convert", "--in", dir + "/in.csv", "--eop", kDataDir + "/eop/eopc04_IAU2000.2015-2022"});
  ASSERT_EQ(with_table.exit_code, 0) << with_table.err;
  EXPECT_EQ(with_table.err, "");
  const CliResult without = RunCli(dir, StarrefBinary(), {"convert", "--in", dir + "/in.csv"});
  ASSERT_EQ(without.exit_code, 0) << without.err;
  EXPECT_THAT(without.err, HasSubstr("warning: no Earth orientation data given"));
  // UT1 − UTC there is about −0.165 s: the two results differ by about 2.5″ (15″/s of rotation).
  const Table a = ParseCsv(with_table.out), b = ParseCsv(without.out);
  const double angle = AngleBetween(a.Quat(0, "ni_q"), b.Quat(0, "ni_q")) * kRadToArcsec;
  EXPECT_GT(angle, 2.0);
  EXPECT_LT(angle, 3.0);
  // Constants override the table: --dut1 0 --xp 0 --yp 0 gives the same as no table at all.
  const CliResult constants =
      RunCli(dir, StarrefBinary(),
             {"convert", "--in", dir + "/in.csv", "--eop", kDataDir + "/eop/eopc04_IAU2000.2015-2022", "--dut1", "0",
              "--xp", "0", "--yp", "0"});
  ASSERT_EQ(constants.exit_code, 0) << constants.err;
  EXPECT_THAT(ParseCsv(constants.out).Quat(0, "ni_q"), RotationNear(b.Quat(0, "ni_q"), 1e-15));
  // Outside the table with --eop-outside error: refused, naming the time.
  WriteWholeFile(dir + "/late.csv", "time,lat_deg,lon_deg,alt_m\n1420000000,34.2,108.9,4000\n");
  const CliResult late = RunCli(dir, StarrefBinary(),
                                {"convert", "--in", dir + "/late.csv", "--eop",
                                 kDataDir + "/eop/eopc04_IAU2000.2015-2022", "--eop-outside", "error"});
  EXPECT_EQ(late.exit_code, 1);
  EXPECT_THAT(late.err, HasSubstr("late.csv:2:1 (time): 2025-01-04T04:26:22"));
}

struct BadInput {
  const char* name;
  const char* text;
  const char* message;  // a regex the one stderr line must match
};

class ConvertCliBadInput : public ::testing::TestWithParam<BadInput> {};

TEST_P(ConvertCliBadInput, FailsWithOneLineNamingFileLineAndColumn) {
  const BadInput& c = GetParam();
  const std::string dir = ScratchDir(std::string("convert_bad_") + c.name);
  WriteWholeFile(dir + "/in.csv", c.text);
  const CliResult r =
      RunCli(dir, StarrefBinary(),
             {"convert", "--in", dir + "/in.csv", "--out", dir + "/out.csv", "--dut1", "0", "--xp", "0", "--yp", "0"});
  EXPECT_NE(r.exit_code, 0);
  ASSERT_EQ(r.ErrLines().size(), 1u) << r.err;
  EXPECT_THAT(r.ErrLines()[0], MatchesRegex(std::string(".*") + c.message + ".*"));
}

void PrintTo(const BadInput& b, std::ostream* os) { *os << b.name; }

INSTANTIATE_TEST_SUITE_P(
    Cases, ConvertCliBadInput,
    ::testing::Values(
        BadInput{"latitude", "time,lat_deg,lon_deg,alt_m\n1250366418,91,0,0\n",
                 "in.csv:2:2 \\(lat_deg\\): lat_deg = 91; must be within \\[-90, 90\\]"},
        BadInput{"nan", "time,lat_deg,lon_deg,alt_m\n1250366418,10,nan,0\n",
                 "in.csv:2:3 \\(lon_deg\\): \"nan\" is not a finite number"},
        BadInput{"infinite", "time,lat_deg,lon_deg,alt_m\n1250366418,10,0,inf\n",
                 "in.csv:2:4 \\(alt_m\\): \"inf\" is not a finite number"},
        BadInput{"norm", "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz\n1250366418,10,0,0,0.9,0,0,0\n",
                 "in.csv:2:5 \\(qw\\): q_is norm = 0.9; must be within 0.0004 of 1 \\(the tolerance follows"},
        BadInput{"norm_of_seven_decimals",
                 "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz\n1250366418,10,0,0,0.9999900,0.0000000,0.0000000,0.0000000\n",
                 "in.csv:2:5 \\(qw\\): q_is norm = 0.99999; must be within 1e-06 of 1"},
        BadInput{"longitude_360", "time,lat_deg,lon_deg,alt_m\n1250366418,10,360,0\n",
                 "in.csv:2:3 \\(lon_deg\\): lon_deg = 360; must be within \\[-180, 360\\)"},
        BadInput{"time", "time,lat_deg,lon_deg,alt_m\nnoon,10,0,0\n",
                 "in.csv:2:1 \\(time\\): time = \"noon\"; not a plain decimal number"},
        BadInput{"missing_column", "time,lat_deg,alt_m\n1250366418,10,0\n", "in.csv:1: missing column \"lon_deg\""},
        BadInput{"missing_quaternion_part", "time,lat_deg,lon_deg,alt_m,qw,qx,qy\n1,1,1,1,1,0,0\n",
                 "missing column \"qz\""},
        BadInput{"empty", "", "in.csv: the file is empty"},
        BadInput{"short_row", "time,lat_deg,lon_deg,alt_m\n1250366418,10,0\n",
                 "in.csv:2:3 \\(lon_deg\\): the row has 3 fields; the header has 4"},
        BadInput{"bad_iso_in_gps", "time,lat_deg,lon_deg,alt_m\n2019-08-20T20:00:00,10,0,0\n",
                 "ISO 8601 strings are UTC"}),
    [](const ::testing::TestParamInfo<BadInput>& param_info) { return std::string(param_info.param.name); });

TEST(ConvertCli, RefusesANumericUtcStreamAcrossALeapSecondButAcceptsIsoStrings) {
  const std::string dir = ScratchDir("convert_leap");
  // POSIX 1483228799 = 2016-12-31T23:59:59, 1483228801 = 2017-01-01T00:00:01.
  WriteWholeFile(dir + "/posix.csv", "time,lat_deg,lon_deg,alt_m\n1483228799,0,0,0\n1483228801,0,0,0\n");
  const CliResult posix =
      RunCli(dir, StarrefBinary(), {"convert", "--in", dir + "/posix.csv", "--time-scale", "utc", "--dut1", "0"});
  EXPECT_EQ(posix.exit_code, 1);
  EXPECT_THAT(posix.err, HasSubstr("posix.csv:3:1 (time)"));
  EXPECT_THAT(posix.err, HasSubstr("GPS or TAI"));
  WriteWholeFile(dir + "/iso.csv",
                 "time,lat_deg,lon_deg,alt_m\n2016-12-31T23:59:59Z,0,0,0\n2016-12-31T23:59:60.5Z,0,0,0\n"
                 "2017-01-01T00:00:01Z,0,0,0\n");
  const CliResult iso =
      RunCli(dir, StarrefBinary(), {"convert", "--in", dir + "/iso.csv", "--time_scale", "utc", "--dut1", "0"});
  EXPECT_EQ(iso.exit_code, 0) << iso.err;
  EXPECT_EQ(ParseCsv(iso.out).rows.size(), 3u);
}

TEST(ConvertCli, AberrationCorrectionAddsItsSizeAndNeedsVelocityForTheVehicleTerm) {
  const std::string dir = ScratchDir("convert_aberration");
  WriteWholeFile(dir + "/in.csv",
                 "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz,vel_n_mps,vel_e_mps,vel_d_mps\n"
                 "1250366418.5,34.2,108.9,4000,0.5,0.5,0.5,0.5,200,0,0\n"
                 "1250366418.54,34.2,108.9,4000,-0.5,0.5,-0.5,0.5,200,0,0\n");
  const std::vector<std::string> base = {"convert", "--in", dir + "/in.csv", "--dut1", "0", "--xp", "0", "--yp", "0"};
  std::vector<std::string> args = base;
  args.insert(args.end(), {"--aberration", "all"});
  const CliResult all = RunCli(dir, StarrefBinary(), args);
  ASSERT_EQ(all.exit_code, 0) << all.err;
  const Table with = ParseCsv(all.out);
  ASSERT_EQ(with.header.back(), "aberration_arcsec");
  const Table without = ParseCsv(RunCli(dir, StarrefBinary(), base).out);
  for (size_t i = 0; i < 2; ++i) {
    const double size = with.Num(i, "aberration_arcsec");
    EXPECT_GT(size, 0.0);
    EXPECT_LT(size, 21.0);
    EXPECT_NEAR(AngleBetween(with.Quat(i, "ns_q"), without.Quat(i, "ns_q")) * kRadToArcsec, size,
                kAberrationSizeToleranceArcsec);
  }
  WriteWholeFile(dir + "/novel.csv", "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz\n1250366418.5,34.2,108.9,4000,1,0,0,0\n");
  const CliResult missing =
      RunCli(dir, StarrefBinary(), {"convert", "--in", dir + "/novel.csv", "--aberration", "vehicle", "--dut1", "0"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.err, HasSubstr("missing column \"vel_n_mps\""));
  EXPECT_THAT(missing.err, HasSubstr("(needed by --aberration vehicle)"));
}

TEST(ConvertCli, UnknownCommandsAndFlagsAreUsageErrors) {
  const std::string dir = ScratchDir("convert_usage");
  EXPECT_EQ(RunCli(dir, StarrefBinary(), {"frobnicate"}).exit_code, 2);
  EXPECT_EQ(RunCli(dir, StarrefBinary(), {}).exit_code, 2);
  EXPECT_NE(RunCli(dir, StarrefBinary(), {"convert", "--no-such-flag"}).exit_code, 0);
  const CliResult missing = RunCli(dir, StarrefBinary(), {"convert", "--in", dir + "/nope.csv"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.err, HasSubstr("nope.csv: cannot open"));
}

}  // namespace
}  // namespace starref
