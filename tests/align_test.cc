// Tests of core/align: pairing by slerp at the same instant, the gap rule, the time offset's
// sign, any input sign, positions across the antimeridian, and the order checks.
#include "core/align.h"

#include <span>
#include <vector>

#include "core/units.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

constexpr int64_t kMs = 1'000'000;

// Altitudes of ~1000 m interpolated linearly between samples: exact but for rounding (~1e-13 m).
constexpr double kInterpolatedAltitudeToleranceM = 1e-9;
// The mean rate of a constant 10°/s turn over up to ±0.1 s: quaternion rounding (~1e-16 rad) over
// the window, ~1e-15 rad/s.
constexpr double kRateToleranceRadPerS = 1e-9;
// The midpoint of ±179.9° taken the short way: a few ulp of the longitude (4e-16 rad at π).
constexpr double kAntimeridianLongitudeToleranceRad = 1e-12;
// The midpoint of 100 m and 200 m is exact in double: rounding only.
constexpr double kAntimeridianAltitudeToleranceM = 1e-12;
// The quarter point, 179.95°, after radians → degrees: a few ulp of 180°, ~3e-14°.
constexpr double kAntimeridianLongitudeToleranceDeg = 1e-9;

// An INS turning at 10°/s about its z axis, sampled every 10 ms from t = 0.
InsSample Ins(int64_t k, bool flip = false) {
  const double t = k * 0.01;
  Eigen::Quaterniond q(Eigen::AngleAxisd(10 * kDegToRad * t, Eigen::Vector3d::UnitZ()));
  if (flip) q.coeffs() = -q.coeffs();
  return {TaiTime{k * 10 * kMs}, q, {0.1 + 1e-6 * k, 0.2, 1000.0 + k}};
}

Eigen::Quaterniond TruthAt(double t) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(10 * kDegToRad * t, Eigen::Vector3d::UnitZ()));
}

TEST(EpochAligner, PairsEachEpochWithTheInsAttitudeAtTheSameInstant) {
  EpochAligner aligner({});
  for (int64_t k = 0; k <= 100; ++k) ASSERT_THAT(aligner.AddIns(Ins(k, k % 3 == 0)), IsOk());
  for (int64_t j = 0; j < 20; ++j) {
    ASSERT_THAT(aligner.AddIhdst({TaiTime{(3 + 40 * j) * kMs + kMs / 10}, Eigen::Quaterniond::Identity()}), IsOk());
  }
  aligner.Finish();
  const std::vector<PairedEpoch> paired = aligner.TakePaired();
  ASSERT_EQ(paired.size(), 20u);
  EXPECT_EQ(aligner.unpaired(), 0);
  for (const PairedEpoch& p : paired) {
    const double t = p.t.ns * 1e-9;
    EXPECT_THAT(p.q_ng, RotationNear(TruthAt(t), 1e-12)) << t;
    EXPECT_NEAR(p.position.alt_m, 1000 + t * 100, kInterpolatedAltitudeToleranceM);
    // The mean rate over ±0.1 s (less at the ends of the stream) is the true 10°/s about z.
    EXPECT_NEAR((p.rate_g - Eigen::Vector3d(0, 0, 10 * kDegToRad)).norm(), 0, kRateToleranceRadPerS) << t;
  }
}

TEST(EpochAligner, PairsALongFlightWhileLettingGoOfOldInsSamples) {
  // 20,000 INS samples (200 s) one at a time, an epoch every 40 ms: the buffer lets go of old
  // samples many times over, and every epoch still pairs with the true attitude.
  EpochAligner aligner({});
  size_t paired = 0;
  int64_t next_epoch_ms = 3;
  for (int64_t k = 0; k < 20000; ++k) {
    ASSERT_THAT(aligner.AddIns(Ins(k)), IsOk());
    while (next_epoch_ms * kMs < k * 10 * kMs) {
      ASSERT_THAT(aligner.AddIhdst({TaiTime{next_epoch_ms * kMs}, Eigen::Quaterniond::Identity()}), IsOk());
      next_epoch_ms += 40;
    }
    for (const PairedEpoch& p : aligner.TakePaired()) {
      ASSERT_THAT(p.q_ng, RotationNear(TruthAt(p.t.ns * 1e-9), 1e-11)) << p.t.ns;
      ++paired;
    }
  }
  aligner.Finish();
  paired += aligner.TakePaired().size();
  EXPECT_EQ(paired, 5000u);
  EXPECT_EQ(aligner.unpaired(), 0);
}

TEST(EpochAligner, TheOffsetMeansTheInsSampleStampedUIsTheInstantUPlusTau) {
  // τ = +20 ms: the IHDST epoch at 0.5 s reads the INS stamped 0.48 s.
  EpochAligner aligner({.time_offset_s = 0.020});
  for (int64_t k = 0; k <= 100; ++k) ASSERT_THAT(aligner.AddIns(Ins(k)), IsOk());
  ASSERT_THAT(aligner.AddIhdst({TaiTime{500 * kMs}, Eigen::Quaterniond::Identity()}), IsOk());
  aligner.Finish();
  const std::vector<PairedEpoch> paired = aligner.TakePaired();
  ASSERT_EQ(paired.size(), 1u);
  EXPECT_THAT(paired[0].q_ng, RotationNear(TruthAt(0.48), 1e-12));
}

TEST(EpochAligner, CountsEpochsWithoutInsOnBothSidesWithinTheGap) {
  EpochAligner aligner({.max_gap_s = 0.015});
  for (int64_t k : {0, 1, 2, 5, 6}) ASSERT_THAT(aligner.AddIns(Ins(k)), IsOk());  // 30 ms hole
  // Before the INS, inside the hole, fine, after the INS; and an invalid epoch.
  for (int64_t ms : {-5, 30, 55, 70}) {
    ASSERT_THAT(aligner.AddIhdst({TaiTime{ms * kMs}, Eigen::Quaterniond::Identity()}), IsOk());
  }
  ASSERT_THAT(aligner.AddIhdst({TaiTime{71 * kMs}, Eigen::Quaterniond::Identity(), false}), IsOk());
  aligner.Finish();
  EXPECT_EQ(aligner.TakePaired().size(), 1u);
  EXPECT_EQ(aligner.unpaired(), 3);
  EXPECT_EQ(aligner.invalid(), 1);
}

TEST(EpochAligner, PairsWhateverTheInterleavingOfTheTwoStreams) {
  // IHDST first, then INS: the epochs wait for their INS.
  EpochAligner aligner({});
  for (int64_t j = 0; j < 5; ++j) {
    ASSERT_THAT(aligner.AddIhdst({TaiTime{(100 + 40 * j) * kMs}, Eigen::Quaterniond::Identity()}), IsOk());
  }
  EXPECT_TRUE(aligner.TakePaired().empty());
  for (int64_t k = 0; k <= 60; ++k) ASSERT_THAT(aligner.AddIns(Ins(k)), IsOk());
  aligner.Finish();
  EXPECT_EQ(aligner.TakePaired().size(), 5u);
}

TEST(EpochAligner, RefusesTimesOutOfOrderAndStaysUsable) {
  EpochAligner aligner({});
  ASSERT_THAT(aligner.AddIns(Ins(5)), IsOk());
  EXPECT_THAT(aligner.AddIns(Ins(5)), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("strictly increasing")));
  EXPECT_THAT(aligner.AddIns(Ins(4)), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("INS sample 1")));
  ASSERT_THAT(aligner.AddIhdst({TaiTime{55 * kMs}, Eigen::Quaterniond::Identity()}), IsOk());
  EXPECT_THAT(aligner.AddIhdst({TaiTime{55 * kMs}, Eigen::Quaterniond::Identity()}),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("IHDST sample")));
  ASSERT_THAT(aligner.AddIns(Ins(6)), IsOk());
  aligner.Finish();
  EXPECT_EQ(aligner.TakePaired().size(), 1u);
}

TEST(EpochAligner, SamplesInBatchesPairAsOneAtATime) {
  // Batches of INS then IHDST (as a server applies them), with a hole in the INS and an invalid
  // epoch: the same epochs, bit for bit, as the samples one at a time in time order.
  std::vector<InsSample> ins;
  for (int64_t k = 0; k <= 400; ++k) {
    if (k < 150 || k > 160) ins.push_back(Ins(k, k % 7 == 0));
  }
  std::vector<IhdstSample> ihdst;
  for (int64_t j = 0; j < 100; ++j) {
    ihdst.push_back({TaiTime{(3 + 40 * j) * kMs}, Eigen::Quaterniond(1, 0, 0.01 * j, 0).normalized(), j % 13 != 5});
  }
  EpochAligner one({}), batched({});
  size_t i = 0, k = 0;
  while (i < ihdst.size() || k < ins.size()) {
    if (k < ins.size() && (i == ihdst.size() || ins[k].t <= ihdst[i].t)) {
      ASSERT_THAT(one.AddIns(ins[k++]), IsOk());
    } else {
      ASSERT_THAT(one.AddIhdst(ihdst[i++]), IsOk());
    }
  }
  for (size_t b = 0; b < 10; ++b) {
    ASSERT_THAT(
        batched.AddIns(std::span(ins).subspan(b * ins.size() / 10, (b + 1) * ins.size() / 10 - b * ins.size() / 10)),
        IsOk());
    ASSERT_THAT(batched.AddIhdst(std::span(ihdst).subspan(b * 10, 10)), IsOk());
  }
  one.Finish();
  batched.Finish();
  const std::vector<PairedEpoch> a = one.TakePaired(), b = batched.TakePaired();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(a.size(), 80u);
  for (size_t n = 0; n < a.size(); ++n) {
    EXPECT_EQ(a[n].t.ns, b[n].t.ns);
    EXPECT_EQ(a[n].q_ng.coeffs(), b[n].q_ng.coeffs()) << n;
    EXPECT_EQ(a[n].rate_g, b[n].rate_g) << n;
    EXPECT_EQ(a[n].position.lat_rad, b[n].position.lat_rad) << n;
  }
  EXPECT_EQ(one.unpaired(), batched.unpaired());
  EXPECT_EQ(one.invalid(), batched.invalid());
  EXPECT_EQ(batched.invalid(), 8);
}

TEST(EpochAligner, AtTheInsBufferCapABatchPairsAsOneAtATime) {
  // An epoch waits at 1 s while INS-only data runs past the buffer's cap of 2^20 samples (about
  // 3 h at 100 Hz), sent as one batch: the epoch pairs with its INS before the oldest go, as it
  // does one sample at a time; a second epoch, older than what is left, is not paired.
  std::vector<InsSample> ins;
  for (int64_t k = 0; k < (int64_t{1} << 20) + 5000; ++k) ins.push_back(Ins(k));
  const IhdstSample early{TaiTime{1000 * kMs}, Eigen::Quaterniond::Identity()};
  EpochAligner one({}), batched({});
  ASSERT_THAT(one.AddIhdst(early), IsOk());
  ASSERT_THAT(batched.AddIhdst(early), IsOk());
  for (const InsSample& s : ins) ASSERT_THAT(one.AddIns(s), IsOk());
  ASSERT_THAT(batched.AddIns(ins), IsOk());
  const std::vector<PairedEpoch> a = one.TakePaired(), b = batched.TakePaired();
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(a[0].q_ng.coeffs(), b[0].q_ng.coeffs());
  EXPECT_EQ(a[0].rate_g, b[0].rate_g);
  EXPECT_EQ(batched.ins_count(), static_cast<int64_t>(ins.size()));
}

TEST(EpochAligner, ABatchWithASampleOutOfOrderAddsNoneAndNamesIt) {
  EpochAligner aligner({});
  ASSERT_THAT(aligner.AddIns(Ins(0)), IsOk());
  const std::vector<InsSample> bad = {Ins(1), Ins(2), Ins(2), Ins(3)};
  EXPECT_THAT(aligner.AddIns(bad), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("INS sample 3 at")));
  EXPECT_EQ(aligner.ins_count(), 1);
  const std::vector<IhdstSample> epochs = {{TaiTime{15 * kMs}, Eigen::Quaterniond::Identity()},
                                           {TaiTime{5 * kMs}, Eigen::Quaterniond::Identity()}};
  EXPECT_THAT(aligner.AddIhdst(epochs), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("IHDST sample 1 at")));
  EXPECT_EQ(aligner.ihdst_count(), 0);
  // Usable afterwards: the good samples still pair.
  ASSERT_THAT(aligner.AddIns(std::vector<InsSample>{Ins(1), Ins(2), Ins(3)}), IsOk());
  ASSERT_THAT(aligner.AddIhdst(std::span(epochs).first(1)), IsOk());
  aligner.Finish();
  EXPECT_EQ(aligner.TakePaired().size(), 1u);
}

TEST(InterpolatePosition, TakesTheShortWayAcrossTheAntimeridian) {
  const GeodeticPosition a{0.5, 179.9 * kDegToRad, 100}, b{0.5, -179.9 * kDegToRad, 200};
  const GeodeticPosition mid = InterpolatePosition(a, b, 0.5);
  EXPECT_NEAR(std::abs(mid.lon_rad), kPi, kAntimeridianLongitudeToleranceRad);
  EXPECT_NEAR(mid.alt_m, 150, kAntimeridianAltitudeToleranceM);
  const GeodeticPosition q = InterpolatePosition(a, b, 0.25);
  EXPECT_NEAR(q.lon_rad * kRadToDeg, 179.95, kAntimeridianLongitudeToleranceDeg);
}

}  // namespace
}  // namespace starref
