// Tests of client/batch_reader: small IHDST and INS files written here become batches numbered
// from 1 that close at a sample count or a time span, merge the two files in time order (each
// file in its own time scale), carry the numbers as written, and fail naming file:line:column.
#include "client/batch_reader.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

// GPS seconds 1,300,000,000 (2021-03-17); the TAI count of the same instant adds the days from
// 1958-01-01 to 1980-01-06 (8040) and GPS − TAI = −19 s.
constexpr int64_t kGpsNs = 1'300'000'000'000'000'000;
constexpr int64_t kGpsToTaiNs = (8040LL * 86'400 + 19) * 1'000'000'000;
constexpr int64_t kMs = 1'000'000;

constexpr char kIhdstHeader[] = "time,qw,qx,qy,qz\n";
constexpr char kInsHeader[] = "time,lat_deg,lon_deg,alt_m,roll_deg,pitch_deg,yaw_deg\n";

std::string Write(const std::string& name, const std::string& text) {
  const std::filesystem::path dir = std::filesystem::path(STARREF_BINARY_DIR) / "test-scratch" / "batch_reader";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

// Rows at kGpsNs + ms milliseconds; the tests that look at values write their own rows.
std::string IhdstRow(int ms) { return "1300000000." + absl::StrFormat("%03d", ms) + ",1,0,0,0\n"; }
std::string InsRow(int ms) { return "1300000000." + absl::StrFormat("%03d", ms) + ",34.2,108.9,4000,1,2,3\n"; }

std::vector<v1::SampleBatch> ReadAll(BatchReader& reader) {
  std::vector<v1::SampleBatch> out;
  for (;;) {
    absl::StatusOr<std::optional<v1::SampleBatch>> b = reader.Next(nullptr);
    EXPECT_THAT(b, IsOk());
    if (!b.ok() || !b->has_value()) return out;
    out.push_back(**b);
  }
}

std::unique_ptr<BatchReader> OpenGps(const std::string& ihdst, const std::string& ins, size_t max_samples,
                                     double max_span_s) {
  absl::StatusOr<std::unique_ptr<BatchReader>> r =
      BatchReader::Open(ihdst, ins, TimeScale::kGps, TimeScale::kGps, max_samples, max_span_s);
  EXPECT_THAT(r, IsOk());
  return r.ok() ? std::move(*r) : nullptr;
}

TEST(BatchReader, CarriesTheNumbersAsWritten) {
  // Unit quaternions (any sign) and a longitude past 180°: what the file says is what is sent.
  const std::string ihdst = Write("values.ihdst.csv", std::string(kIhdstHeader) + "1300000000.000,0.5,-0.5,0.5,-0.5\n");
  const std::string ins = Write("values.ins.csv",
                                "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz\n"
                                "1300000000.010,-33.5,359.75,-12.5,-0.5,0.5,-0.5,0.5\n");
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 100, 10);
  ASSERT_NE(r, nullptr);
  const std::vector<v1::SampleBatch> batches = ReadAll(*r);
  ASSERT_EQ(batches.size(), 1u);
  const v1::IhdstColumns& i = batches[0].ihdst();
  EXPECT_THAT(i.time_ns(), ElementsAre(kGpsNs));
  EXPECT_THAT(i.q_is_w(), ElementsAre(0.5));
  EXPECT_THAT(i.q_is_x(), ElementsAre(-0.5));
  EXPECT_THAT(i.q_is_y(), ElementsAre(0.5));
  EXPECT_THAT(i.q_is_z(), ElementsAre(-0.5));
  EXPECT_THAT(i.valid(), IsEmpty());  // no valid column: every sample valid, none sent
  const v1::InsColumns& n = batches[0].ins();
  EXPECT_THAT(n.time_ns(), ElementsAre(kGpsNs + 10 * kMs));
  EXPECT_THAT(n.lat_deg(), ElementsAre(-33.5));
  EXPECT_THAT(n.lon_deg(), ElementsAre(359.75));
  EXPECT_THAT(n.alt_m(), ElementsAre(-12.5));
  EXPECT_THAT(n.q_ng_w(), ElementsAre(-0.5));
  EXPECT_THAT(n.q_ng_x(), ElementsAre(0.5));
  EXPECT_THAT(n.q_ng_y(), ElementsAre(-0.5));
  EXPECT_THAT(n.q_ng_z(), ElementsAre(0.5));
  EXPECT_THAT(n.roll_deg(), IsEmpty());
}

TEST(BatchReader, ChecksEachRowAndSendsAQuaternionWithFewDecimalsNormalised) {
  // 0.70711 printed to 5 decimals: norm² = 2·0.70711² = 1.0000090642, |‖q‖ − 1| = 4.5e-6, past the
  // API's 1e-6 but within the 4e-5 that 5 decimals allow; the server gets q/‖q‖.
  const std::string ihdst =
      Write("few-decimals.ihdst.csv", std::string(kIhdstHeader) + "1300000000.000,0.70711,0,0,0.70711\n");
  const std::string ins = Write("few-decimals.ins.csv", std::string(kInsHeader) + InsRow(10));
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 100, 10);
  ASSERT_NE(r, nullptr);
  const std::vector<v1::SampleBatch> batches = ReadAll(*r);
  ASSERT_EQ(batches.size(), 1u);
  const v1::IhdstColumns& i = batches[0].ihdst();
  constexpr double kHalfSqrt2 = 0.70710678118654752;
  constexpr double kNormalisedTolerance = 1e-15;
  EXPECT_NEAR(i.q_is_w(0), kHalfSqrt2, kNormalisedTolerance);
  EXPECT_NEAR(i.q_is_z(0), kHalfSqrt2, kNormalisedTolerance);

  // A longitude of 360 (the same meridian as 0, which is to be written so) is refused at its row.
  const std::string lon360 = Write("lon360.ins.csv", std::string(kInsHeader) + "1300000000.010,34.2,360,4000,1,2,3\n");
  r = OpenGps(Write("one.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0)), lon360, 100, 10);
  ASSERT_NE(r, nullptr);
  EXPECT_THAT(r->Next(nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr(lon360 + ":2:3 (lon_deg): lon_deg = 360; must be within [-180, 360)")));
}

TEST(BatchReader, MergesTheFilesInTimeOrderTheInsFirstOnATie) {
  const std::string ihdst =
      Write("merge.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0) + IhdstRow(40) + IhdstRow(80));
  const std::string ins =
      Write("merge.ins.csv", std::string(kInsHeader) + InsRow(0) + InsRow(10) + InsRow(50) + InsRow(90));
  // One sample a batch: the order of the batches is the order of the merge.
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 1, 10);
  ASSERT_NE(r, nullptr);
  std::vector<std::string> order;
  std::vector<uint64_t> sequences;
  for (const v1::SampleBatch& b : ReadAll(*r)) {
    sequences.push_back(b.sequence());
    ASSERT_EQ(b.ihdst().time_ns_size() + b.ins().time_ns_size(), 1);
    const bool ins_row = b.ins().time_ns_size() == 1;
    const int64_t t = ins_row ? b.ins().time_ns(0) : b.ihdst().time_ns(0);
    order.push_back(absl::StrFormat("%s%d", ins_row ? "ins@" : "ihdst@", (t - kGpsNs) / kMs));
  }
  EXPECT_THAT(order, ElementsAre("ins@0", "ihdst@0", "ins@10", "ihdst@40", "ins@50", "ihdst@80", "ins@90"));
  EXPECT_THAT(sequences, ElementsAre(1, 2, 3, 4, 5, 6, 7));
}

TEST(BatchReader, ABatchClosesAtMaxSamplesAndTheNumbersRunFromOne) {
  const std::string ihdst =
      Write("count.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0) + IhdstRow(40) + IhdstRow(80));
  const std::string ins =
      Write("count.ins.csv", std::string(kInsHeader) + InsRow(10) + InsRow(20) + InsRow(30) + InsRow(50));
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 3, 10);
  ASSERT_NE(r, nullptr);
  const std::vector<v1::SampleBatch> b = ReadAll(*r);
  ASSERT_EQ(b.size(), 3u);  // 7 samples: 3 + 3 + 1
  EXPECT_EQ(b[0].sequence(), 1u);
  EXPECT_EQ(b[1].sequence(), 2u);
  EXPECT_EQ(b[2].sequence(), 3u);
  EXPECT_THAT(b[0].ihdst().time_ns(), ElementsAre(kGpsNs));
  EXPECT_THAT(b[0].ins().time_ns(), ElementsAre(kGpsNs + 10 * kMs, kGpsNs + 20 * kMs));
  EXPECT_THAT(b[1].ihdst().time_ns(), ElementsAre(kGpsNs + 40 * kMs));
  EXPECT_THAT(b[1].ins().time_ns(), ElementsAre(kGpsNs + 30 * kMs, kGpsNs + 50 * kMs));
  EXPECT_THAT(b[2].ihdst().time_ns(), ElementsAre(kGpsNs + 80 * kMs));
  EXPECT_EQ(b[2].ins().time_ns_size(), 0);
  // At the end it stays at the end.
  for (int k = 0; k < 2; ++k) {
    const absl::StatusOr<std::optional<v1::SampleBatch>> end = r->Next(nullptr);
    ASSERT_THAT(end, IsOk());
    EXPECT_FALSE(end->has_value());
  }
}

TEST(BatchReader, ABatchClosesWhenItWouldSpanMoreThanMaxSpan) {
  const std::string ihdst =
      Write("span.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0) + IhdstRow(50) + IhdstRow(200));
  const std::string ins = Write("span.ins.csv", std::string(kInsHeader) + InsRow(20) + InsRow(51) + InsRow(240));
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 100, 0.05);
  ASSERT_NE(r, nullptr);
  std::vector<int64_t> starts;
  std::vector<v1::SampleBatch> b;
  for (;;) {
    absl::StatusOr<std::optional<v1::SampleBatch>> next = r->Next(nullptr);
    ASSERT_THAT(next, IsOk());
    if (!next->has_value()) break;
    b.push_back(**next);
    starts.push_back(r->batch_start().ns);
  }
  // 50 ms after the first sample still belongs (a span of exactly 0.05 s); 51 ms does not.
  ASSERT_EQ(b.size(), 3u);
  EXPECT_THAT(b[0].ihdst().time_ns(), ElementsAre(kGpsNs, kGpsNs + 50 * kMs));
  EXPECT_THAT(b[0].ins().time_ns(), ElementsAre(kGpsNs + 20 * kMs));
  EXPECT_THAT(b[1].ins().time_ns(), ElementsAre(kGpsNs + 51 * kMs));
  EXPECT_EQ(b[1].ihdst().time_ns_size(), 0);
  EXPECT_THAT(b[2].ihdst().time_ns(), ElementsAre(kGpsNs + 200 * kMs));
  EXPECT_THAT(b[2].ins().time_ns(), ElementsAre(kGpsNs + 240 * kMs));
  // batch_start is the TAI instant of each batch's first sample.
  EXPECT_THAT(starts,
              ElementsAre(kGpsNs + kGpsToTaiNs, kGpsNs + kGpsToTaiNs + 51 * kMs, kGpsNs + kGpsToTaiNs + 200 * kMs));
}

TEST(BatchReader, EachFileIsReadInItsOwnScaleAndSentInTheSessionsScale) {
  const std::string ihdst = Write("scale.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0) + IhdstRow(40));
  // The same instants as GPS 1300000000.010 and .030, written as TAI seconds.
  const std::string ins = Write("scale.ins.csv", std::string(kInsHeader) +
                                                     "1994656019.010,34.2,108.9,4000,1,2,3\n"
                                                     "1994656019.030,34.2,108.9,4000,1,2,3\n");
  absl::StatusOr<std::unique_ptr<BatchReader>> r =
      BatchReader::Open(ihdst, ins, TimeScale::kGps, TimeScale::kTai, 100, 10);
  ASSERT_THAT(r, IsOk());
  const std::vector<v1::SampleBatch> b = ReadAll(**r);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_THAT(b[0].ins().time_ns(), ElementsAre(kGpsNs + 10 * kMs, kGpsNs + 30 * kMs));
  EXPECT_THAT(b[0].ins().roll_deg(), ElementsAre(1, 1));
  EXPECT_THAT(b[0].ins().pitch_deg(), ElementsAre(2, 2));
  EXPECT_THAT(b[0].ins().yaw_deg(), ElementsAre(3, 3));
  // UTC: ISO 8601 in the file, POSIX nanoseconds in the batch (2021-03-15T12:00:00Z = 1615809600).
  const std::string utc_ihdst = Write("utc.ihdst.csv", std::string(kIhdstHeader) + "2021-03-15T12:00:00.25Z,1,0,0,0\n");
  const std::string utc_ins = Write("utc.ins.csv", std::string(kInsHeader) + "1615809600.5,34.2,108.9,4000,1,2,3\n");
  absl::StatusOr<std::unique_ptr<BatchReader>> u =
      BatchReader::Open(utc_ihdst, utc_ins, TimeScale::kUtc, TimeScale::kUtc, 100, 10);
  ASSERT_THAT(u, IsOk());
  const std::vector<v1::SampleBatch> ub = ReadAll(**u);
  ASSERT_EQ(ub.size(), 1u);
  EXPECT_THAT(ub[0].ihdst().time_ns(), ElementsAre(1'615'809'600'250'000'000));
  EXPECT_THAT(ub[0].ins().time_ns(), ElementsAre(1'615'809'600'500'000'000));
}

TEST(BatchReader, TheValidColumnIsSentOnlyWhenTheFileHasOne) {
  const std::string ihdst = Write("valid.ihdst.csv",
                                  "time,qw,qx,qy,qz,valid\n"
                                  "1300000000.000,1,0,0,0,1\n"
                                  "1300000000.040,1,0,0,0,0\n"
                                  "1300000000.080,1,0,0,0,\n");
  const std::string ins = Write("valid.ins.csv", std::string(kInsHeader) + InsRow(10));
  std::unique_ptr<BatchReader> r = OpenGps(ihdst, ins, 100, 10);
  ASSERT_NE(r, nullptr);
  const std::vector<v1::SampleBatch> b = ReadAll(*r);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_THAT(b[0].ihdst().valid(), ElementsAre(true, false, true));  // empty: valid
}

TEST(BatchReader, ErrorsNameTheFileTheLineAndTheColumn) {
  const std::string good_ins = Write("err.ins.csv", std::string(kInsHeader) + InsRow(10));
  const std::string bad_q = Write("err-q.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0) + IhdstRow(40) +
                                                         "# a comment counts as a line\n"
                                                         "1300000000.080,1,abc,0,0\n");
  std::unique_ptr<BatchReader> r = OpenGps(bad_q, good_ins, 2, 10);
  ASSERT_NE(r, nullptr);
  // The rows before the bad one are delivered first.
  ASSERT_THAT(r->Next(nullptr), IsOk());
  EXPECT_THAT(r->Next(nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(bad_q + ":5:3 (qx): \"abc\" is not a number")));

  const std::string bad_valid = Write("err-valid.ihdst.csv", "time,qw,qx,qy,qz,valid\n1300000000.0,1,0,0,0,yes\n");
  r = OpenGps(bad_valid, good_ins, 100, 10);
  ASSERT_NE(r, nullptr);
  EXPECT_THAT(r->Next(nullptr), StatusIs(absl::StatusCode::kInvalidArgument,
                                         HasSubstr(bad_valid + ":2:6 (valid): \"yes\"; must be 1 or 0")));

  const std::string back = Write("err-back.ins.csv", std::string(kInsHeader) + InsRow(10) + InsRow(5));
  r = OpenGps(Write("err.ihdst.csv", std::string(kIhdstHeader) + IhdstRow(0)), back, 100, 10);
  ASSERT_NE(r, nullptr);
  EXPECT_THAT(r->Next(nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr(back + ":3:1 (time): time 1300000000.005 is not after that of line 2")));

  const std::string no_alt = Write("err-noalt.ins.csv", "time,lat_deg,lon_deg,roll_deg,pitch_deg,yaw_deg\n");
  EXPECT_THAT(BatchReader::Open(Write("err.ihdst.csv", kIhdstHeader), no_alt, TimeScale::kGps, TimeScale::kGps, 1, 1),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(no_alt + ":1: missing column \"alt_m\"")));
}

TEST(TimeSpan, GivesTheFirstAndLastTimeOfAFile) {
  const std::string ins = Write("span-of.ins.csv", std::string(kInsHeader) + InsRow(10) + InsRow(20) + InsRow(990));
  const absl::StatusOr<std::pair<TaiTime, TaiTime>> span = TimeSpan(ins, TimeScale::kGps);
  ASSERT_THAT(span, IsOk());
  EXPECT_EQ(span->first.ns, kGpsNs + kGpsToTaiNs + 10 * kMs);
  EXPECT_EQ(span->second.ns, kGpsNs + kGpsToTaiNs + 990 * kMs);
  const std::string empty = Write("span-empty.ins.csv", kInsHeader);
  EXPECT_THAT(TimeSpan(empty, TimeScale::kGps),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(empty + ": no samples")));
}

}  // namespace
}  // namespace starref
