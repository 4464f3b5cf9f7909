// Tests of formats/aem_reader and formats/aem_writer: CCSDS AEM 504.0-B-2 (and version 1) as the
// standard writes it. The messages below are written here from the standard's text (annex F5.4's
// worked quaternion, annex G's figure G-4 and G-5 examples with their omitted rows left out);
// no file of another tool is copied.
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/frames.h"
#include "erfa.h"
#include "formats/aem_reader.h"
#include "formats/aem_writer.h"
#include "formats/sample_readers.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::AllOf;
using ::testing::HasSubstr;

std::string Write(const std::string& name, const std::string& text) {
  const std::string dir = std::string(STARREF_BINARY_DIR) + "/test-scratch/aem_test";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::vector<IhdstSample> ReadTracker(const std::string& path, absl::Status* status = nullptr,
                                     Warnings* warnings = nullptr) {
  std::vector<IhdstSample> out;
  absl::StatusOr<IhdstReader> r = IhdstReader::Open(path, TimeScale::kGps);
  if (!r.ok()) {
    if (status) *status = r.status();
    return out;
  }
  while (true) {
    absl::StatusOr<std::optional<IhdstSample>> s = r->Next(warnings);
    if (!s.ok()) {
      if (status) *status = s.status();
      return out;
    }
    if (!*s) break;
    out.push_back(**s);
  }
  if (status) *status = absl::OkStatus();
  return out;
}

absl::Status ReadError(const std::string& name, const std::string& text) {
  absl::Status status;
  ReadTracker(Write(name, text), &status);
  return status;
}

double AngleRad(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return 2 * std::asin(std::min(1.0, (a.conjugate() * b).vec().norm()));
}

// A one-segment message of version 2 from ICRF to the tracker.
std::string Message(const std::string& metadata, const std::string& data, const std::string& version = "2.0") {
  return "CCSDS_AEM_VERS = " + version +
         "\nCREATION_DATE = 2026-12-21T10:00:00\nORIGINATOR = TEST\n\nMETA_START\nOBJECT_NAME = TEST\n"
         "OBJECT_ID = 2026-001A\n" +
         metadata + "META_STOP\n\nDATA_START\n" + data + "DATA_STOP\n";
}

const std::string kIcrfToTracker =
    "REF_FRAME_A = ICRF\nREF_FRAME_B = STARTRACKER_1\nTIME_SYSTEM = UTC\nSTART_TIME = 2019-08-20T20:00:00\n"
    "STOP_TIME = 2019-08-20T20:00:01\nATTITUDE_TYPE = QUATERNION\n";

TEST(AemReader, TheAnnexF54QuaternionPutsFrameBsZAxisWhereTheStandardSays) {
  // Q1 = 0.0805, Q2 = 0.0334, Q3 = 0.9204, QC = 0.3812: B's z axis at (0.1736, 0, 0.9848) in A.
  const std::vector<IhdstSample> s =
      ReadTracker(Write("f54.aem", Message(kIcrfToTracker, "2019-08-20T20:00:00.000 0.0805 0.0334 0.9204 0.3812\n")));
  ASSERT_EQ(s.size(), 1u);
  const Eigen::Vector3d z_b_in_a = s[0].q_is * Eigen::Vector3d::UnitZ();
  // To the four decimals the standard prints both with.
  EXPECT_NEAR(z_b_in_a.x(), 0.1736, 2e-4);
  EXPECT_NEAR(z_b_in_a.y(), 0.0, 2e-4);
  EXPECT_NEAR(z_b_in_a.z(), 0.9848, 2e-4);
}

TEST(AemReader, VersionOneScalarFirstAndBToAGiveTheSameAttitude) {
  const std::string data_v2 = "2019-08-20T20:00:00.000 0.0805 0.0334 0.9204 0.3812\n";
  const std::vector<IhdstSample> v2 = ReadTracker(Write("v2.aem", Message(kIcrfToTracker, data_v2)));
  const std::string v1_meta =
      "REF_FRAME_A = ICRF\nREF_FRAME_B = STARTRACKER_1\nATTITUDE_DIR = B2A\nTIME_SYSTEM = UTC\n"
      "START_TIME = 2019-08-20T20:00:00\nSTOP_TIME = 2019-08-20T20:00:01\nATTITUDE_TYPE = QUATERNION\n"
      "QUATERNION_TYPE = FIRST\n";
  // B to A is the inverse rotation: the conjugate, scalar first.
  const std::vector<IhdstSample> v1 =
      ReadTracker(Write("v1.aem", Message(v1_meta, "2019-08-20T20:00:00.000 0.3812 -0.0805 -0.0334 -0.9204\n", "1.0")));
  ASSERT_EQ(v2.size(), 1u);
  ASSERT_EQ(v1.size(), 1u);
  EXPECT_LT(AngleRad(v1[0].q_is, v2[0].q_is), 1e-15);
  // Version 1, A to B, scalar last: the same numbers as version 2.
  std::string a2b_last = v1_meta;
  a2b_last.replace(a2b_last.find("B2A"), 3, "A2B");
  a2b_last.replace(a2b_last.find("FIRST"), 5, "LAST");
  const std::vector<IhdstSample> v1_last = ReadTracker(Write("v1last.aem", Message(a2b_last, data_v2, "1.0")));
  ASSERT_EQ(v1_last.size(), 1u);
  EXPECT_LT(AngleRad(v1_last[0].q_is, v2[0].q_is), 1e-15);
}

TEST(AemReader, VersionTwoRefusesTheKeywordsItRemovedAndVersionOneNeedsThem) {
  EXPECT_THAT(ReadError("v2dir.aem", Message(kIcrfToTracker + "ATTITUDE_DIR = A2B\n", "")),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       AllOf(HasSubstr("v2dir.aem:14: ATTITUDE_DIR is not a keyword of AEM version 2.0"),
                             HasSubstr("CCSDS_AEM_VERS = 1.0"))));
  EXPECT_THAT(
      ReadError("v2type.aem", Message(kIcrfToTracker + "QUATERNION_TYPE = LAST\n", "")),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("QUATERNION_TYPE is not a keyword of AEM version 2.0")));
  EXPECT_THAT(ReadError("v1nodir.aem", Message(kIcrfToTracker + "QUATERNION_TYPE = LAST\n", "", "1.0")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("has no ATTITUDE_DIR")));
  EXPECT_THAT(ReadError("v1notype.aem", Message(kIcrfToTracker + "ATTITUDE_DIR = A2B\n", "", "1.0")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("has no QUATERNION_TYPE")));
  EXPECT_THAT(ReadError("v3.aem", Message(kIcrfToTracker, "", "3.0")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("v3.aem:1: CCSDS_AEM_VERS = 3.0")));
}

// Figure G-4 of 504.0-B-2: two segments, EME2000 to SC_BODY_1, UTC, useable spans inside the
// total spans, 5-digit quaternions.
const char kFigureG4[] = R"(CCSDS_AEM_VERS = 2.0
CREATION_DATE = 2002-11-04T17:22:31
ORIGINATOR    = NASA/JPL
MESSAGE_ID    = A701523

META_START
COMMENT This file was produced by M.R. Somebody, MSOO NAV/JPL.
COMMENT It is to be used for attitude reconstruction only. The relative accuracy of these
COMMENT attitudes is 0.1 degrees per axis.
OBJECT_NAME       = MARS_GLOBAL_SURVEYOR
OBJECT_ID         = 1996-062A
CENTER_NAME       = MARS BARYCENTER
REF_FRAME_A         = EME2000
REF_FRAME_B         = SC_BODY_1
TIME_SYSTEM       = UTC
START_TIME        = 1996-11-28T21:29:07.2555
USEABLE_START_TIME = 1996-11-28T22:08:02.5555
USEABLE_STOP_TIME  = 1996-11-30T01:18:02.5555
STOP_TIME         = 1996-11-30T01:28:02.5555
ATTITUDE_TYPE     = QUATERNION
INTERPOLATION_METHOD = HERMITE
INTERPOLATION_DEGREE = 7
META_STOP

DATA_START
1996-11-28T21:29:07.2555 0.56748 0.03146 0.45689 0.68427
1996-11-28T22:08:03.5555 0.42319 -0.45697 0.23784 0.74533
1996-11-28T22:08:04.5555 -0.84532 0.26974 -0.06532 0.45652
1996-11-30T01:28:02.5555 0.74563 -0.45375 0.36875 0.31964
DATA_STOP

META_START
COMMENT This block begins after trajectory correction maneuver TCM-3.
OBJECT_NAME       = mars_global_surveyor
OBJECT_ID         = 1996-062A
CENTER_NAME       = MARS BARYCENTER
REF_FRAME_A         = EME2000
REF_FRAME_B         = SC_BODY_1
TIME_SYSTEM       = UTC
START_TIME        = 1996-12-18T12:05:00.5555
USEABLE_START_TIME = 1996-12-18T12:10:00.5555
USEABLE_STOP_TIME  = 1996-12-28T21:23:00.5555
STOP_TIME         = 1996-12-28T21:28:00.5555
ATTITUDE_TYPE     = QUATERNION
META_STOP

DATA_START
1996-12-18T12:05:00.5555 -0.64585 0.018542 -0.23854 0.72501
1996-12-18T12:10:05.5555 0.87451 -0.43475 0.13458 0.16767
1996-12-18T12:10:10.5555 0.03125 -0.65874 0.23458 0.71418
1996-12-28T21:28:00.5555 -0.25485 0.58745 -0.36845 0.67394
DATA_STOP
)";

TEST(AemReader, FigureG4ReadsBothSegmentsInsideTheirUseableSpansWithTheFrameBias) {
  absl::Status status;
  const std::vector<IhdstSample> s = ReadTracker(Write("g4.aem", kFigureG4), &status);
  ASSERT_THAT(status, IsOk());
  // The first and last row of each segment lie outside its useable span.
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0].t, *ParseIsoUtc("1996-11-28T22:08:03.5555Z", nullptr));
  EXPECT_EQ(s[3].t, *ParseIsoUtc("1996-12-18T12:10:10.5555Z", nullptr));
  // q_is = rbᵀ ⊗ q_(EME2000, body), rb from ERFA's eraBp06 directly.
  double rb[3][3], rp[3][3], rbp[3][3];
  eraBp06(2451545.0, 0.0, rb, rp, rbp);
  Eigen::Matrix3d c_j2000_gcrs;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c_j2000_gcrs(i, j) = rb[j][i];
  const Eigen::Quaterniond q_ab = Eigen::Quaterniond(0.74533, 0.42319, -0.45697, 0.23784).normalized();
  const Eigen::Quaterniond expected = Eigen::Quaterniond(c_j2000_gcrs) * q_ab;
  EXPECT_LT(AngleRad(s[0].q_is, expected), 1e-14);
  // The bias is about 23 mas: not nothing at the tracker's arc-second level.
  EXPECT_NEAR(AngleRad(s[0].q_is, q_ab) * kRadToArcsec * 1e3, 23, 3);
}

TEST(AemReader, FigureG5SpinDataAreRefusedNamingTheKeywordAndLine) {
  const std::string g5 = R"(CCSDS_AEM_VERS = 2.0
CREATION_DATE = 2008-071T17:09:49
ORIGINATOR    = GSFC
MESSAGE_ID    = 7077456

META_START
OBJECT_NAME = ST5-224
OBJECT_ID   = 2006-224A
CENTER_NAME = EARTH
REF_FRAME_A = J2000
REF_FRAME_B = SC_BODY_1
TIME_SYSTEM = UTC
START_TIME  = 2006-090T05:00:00.071
USEABLE_START_TIME = 2006-090T05:00:00.071
USEABLE_STOP_TIME  = 2006-090T05:00:00.946
STOP_TIME          = 2006-090T05:00:00.946
ATTITUDE_TYPE      = SPIN
META_STOP

DATA_START
COMMENT Spin KF ground solution, SPINKF rates
2006-090T05:00:00.071 2.6862511e+002 6.8448486e+001 1.5969509e+002 -1.0996528e+002
DATA_STOP
)";
  EXPECT_THAT(ReadError("g5.aem", g5),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       AllOf(HasSubstr("g5.aem:17: ATTITUDE_TYPE = SPIN"), HasSubstr("quaternion"))));
}

TEST(AemReader, DayOfYearEpochsAndEveryTimeSystem) {
  EXPECT_EQ(*ParseCalendarTime(TimeScale::kUtc, "2006-090T05:00:00.071", nullptr),
            *ParseIsoUtc("2006-03-31T05:00:00.071Z", nullptr));
  EXPECT_EQ(*ParseCalendarTime(TimeScale::kUtc, "2016-366T23:59:60.5Z", nullptr),
            *ParseIsoUtc("2016-12-31T23:59:60.5Z", nullptr));
  EXPECT_THAT(ParseCalendarTime(TimeScale::kUtc, "2017-366T00:00:00", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no such day of the year")));
  // 2017-01-01T00:00:00 UTC on the other scales: TAI − UTC = 37 s, GPS − UTC = 18 s, TT − TAI = 32.184 s.
  const TaiTime t = *ParseIsoUtc("2017-01-01T00:00:00Z", nullptr);
  EXPECT_EQ(*ParseCalendarTime(TimeScale::kTai, "2017-01-01T00:00:37", nullptr), t);
  EXPECT_EQ(*ParseCalendarTime(TimeScale::kGps, "2017-001T00:00:18.000", nullptr), t);
  EXPECT_EQ(*ParseCalendarTime(TimeScale::kTt, "2017-01-01T00:01:09.184", nullptr), t);
  EXPECT_THAT(ParseCalendarTime(TimeScale::kTai, "2016-12-31T23:59:60", nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("second 60 exists only in UTC")));
  for (const TimeScale scale : {TimeScale::kUtc, TimeScale::kTai, TimeScale::kGps, TimeScale::kTt}) {
    const TaiTime leap = *ParseIsoUtc("2016-12-31T23:59:60.123456789Z", nullptr);
    EXPECT_EQ(*ParseCalendarTime(scale, FormatCalendarTime(scale, leap), nullptr), leap) << TimeScaleName(scale);
  }
  EXPECT_EQ(FormatCalendarTime(TimeScale::kUtc, *ParseIsoUtc("2016-12-31T23:59:60.25Z", nullptr)),
            "2016-12-31T23:59:60.250000000");
}

TEST(AemReader, AnAemInUtcAcrossALeapSecondReadsSecond60) {
  const std::string data =
      "2016-12-31T23:59:59.500 0 0 0 1\n2016-12-31T23:59:60.000 0 0 0 1\n2016-12-31T23:59:60.500 0 0 0 1\n"
      "2017-01-01T00:00:00.000 0 0 0 1\n";
  absl::Status status;
  const std::vector<IhdstSample> s = ReadTracker(Write("leap.aem", Message(kIcrfToTracker, data)), &status);
  ASSERT_THAT(status, IsOk());
  ASSERT_EQ(s.size(), 4u);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(s[i].t.ns - s[i - 1].t.ns, 500'000'000) << i;
}

TEST(AemReader, KeywordsAndValuesInAnyCaseWithBlanksAndAByteOrderMark) {
  const std::string text =
      "\xEF\xBB\xBF\nccsds_aem_vers = 2.0\ncomment written by another tool\ncreation_date = 2026-355T10:00:00\n"
      "originator = other\nmeta_start\nobject_name = test\nobject_id = unknown\nref_frame_a = gcrf\n"
      "ref_frame_b = sc body 1\ntime_system = tai\nstart_time = 2019-08-20t20:00:00\nstop_time = "
      "2019-08-20t20:00:01\nattitude_type = quaternion/angvel\nmeta_stop\ndata_start\n"
      "2019-232T20:00:37.000   0.0805\t0.0334 0.9204 0.3812  0.1 0.2 0.3\ndata_stop\n";
  absl::Status status;
  const std::vector<IhdstSample> s = ReadTracker(Write("case.aem", text), &status);
  ASSERT_THAT(status, IsOk());
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].t, *ParseIsoUtc("2019-08-20T20:00:00Z", nullptr));
  EXPECT_NEAR((s[0].q_is * Eigen::Vector3d::UnitZ()).x(), 0.1736, 1e-4);
}

TEST(AemReader, TheTrackerMayBeFrameAWithTheInertialFrameAsB) {
  const std::string meta =
      "REF_FRAME_A = STARTRACKER_1\nREF_FRAME_B = ICRF\nTIME_SYSTEM = UTC\nATTITUDE_TYPE = QUATERNION\n";
  const std::vector<IhdstSample> s =
      ReadTracker(Write("swapped.aem", Message(meta, "2019-08-20T20:00:00.000 -0.0805 -0.0334 -0.9204 0.3812\n")));
  ASSERT_EQ(s.size(), 1u);
  EXPECT_NEAR((s[0].q_is * Eigen::Vector3d::UnitZ()).x(), 0.1736, 1e-4);
}

TEST(AemReader, RefusesWhatItCannotReadNamingFileLineAndKeyword) {
  const std::string row = "2019-08-20T20:00:00.000 0.0805 0.0334 0.9204 0.3812\n";
  std::string itrf = kIcrfToTracker;
  itrf.replace(itrf.find("ICRF"), 4, "ITRF");
  EXPECT_THAT(ReadError("itrf.aem", Message(itrf, row)),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       AllOf(HasSubstr("itrf.aem:8: REF_FRAME_A = ITRF and REF_FRAME_B = STARTRACKER_1"),
                             HasSubstr("neither is an inertial frame"))));
  std::string tdb = kIcrfToTracker;
  tdb.replace(tdb.find("UTC"), 3, "TDB");
  EXPECT_THAT(ReadError("tdb.aem", Message(tdb, row)),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("tdb.aem:10: TIME_SYSTEM = TDB")));
  EXPECT_THAT(ReadError("norm.aem", Message(kIcrfToTracker, "2019-08-20T20:00:00.000 0.0805 0.0334 0.9204 0.39\n")),
              StatusIs(absl::StatusCode::kInvalidArgument, AllOf(HasSubstr("norm.aem:17:"), HasSubstr("norm = "))));
  EXPECT_THAT(ReadError("order.aem", Message(kIcrfToTracker, row + row)),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("order.aem:18: epoch")));
  EXPECT_THAT(ReadError("count.aem", Message(kIcrfToTracker, "2019-08-20T20:00:00.000 0.0805 0.0334 0.9204\n")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("count.aem:17: 3 values after the epoch")));
  std::string unterminated = Message(kIcrfToTracker, row);
  unterminated.resize(unterminated.size() - std::string("DATA_STOP\n").size());
  EXPECT_THAT(ReadError("open.aem", unterminated),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("without DATA_STOP")));
  EXPECT_THAT(ReadError("epoch.aem", Message(kIcrfToTracker, "2019-02-30T20:00:00 0.0805 0.0334 0.9204 0.3812\n")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no such calendar date")));
}

TEST(AemReader, PrintedToFiveDigitsTheNormFollowsTheDigitsRule) {
  // |q| − 1 ≈ 1e-5 here, under 4·10⁻⁵ for five decimals, and over the API's 1e-6.
  absl::Status status;
  const std::vector<IhdstSample> s = ReadTracker(
      Write("digits.aem", Message(kIcrfToTracker, "2019-08-20T20:00:00.000 0.56750 0.03146 0.45689 0.68427\n")),
      &status);
  ASSERT_THAT(status, IsOk());
  EXPECT_NEAR(s[0].q_is.norm(), 1.0, 1e-15);
}

TEST(AemWriter, WhatItWritesReadsBackWithinOneNanoradianAcrossALeapSecond) {
  AemSegmentToWrite segment;
  segment.ref_frame_a = "GCRF";
  segment.ref_frame_b = "IMU_FRAME_1";
  segment.time_scale = TimeScale::kUtc;
  segment.created = *ParseIsoUtc("2026-12-21T10:00:00Z", nullptr);
  std::vector<TimedAttitude> written;
  const TaiTime start = *ParseIsoUtc("2016-12-31T23:59:58Z", nullptr);
  for (int i = 0; i < 40; ++i) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.37 * i - 3, Eigen::Vector3d(1, -2, 0.5 + i).normalized()));
    written.push_back({TaiTime{start.ns + int64_t{i} * 100'000'001}, i % 2 ? q : Eigen::Quaterniond(-q.coeffs())});
  }
  std::ostringstream text;
  WriteAem(text, segment, written);
  EXPECT_THAT(text.str(), HasSubstr("2016-12-31T23:59:60.000000020 "));
  const std::vector<IhdstSample> back = ReadTracker(Write("written.aem", text.str()));
  ASSERT_EQ(back.size(), written.size());
  for (size_t i = 0; i < written.size(); ++i) {
    EXPECT_EQ(back[i].t, written[i].t) << i;
    EXPECT_LT(AngleRad(back[i].q_is, written[i].q_ab), 1e-9) << i;
  }
}

}  // namespace
}  // namespace starref
