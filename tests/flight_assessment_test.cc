// Tests of core/flight_assessment: AssessFlight on short simulated flights (core/sim, seeded)
// recovers the installation and misalignment the flight was made with, leaves residuals of the
// size the sensor noise predicts, reports a clean verdict with its counts and span, finds an INS
// clock offset when asked to, and refuses bad options and flights with nothing to pair.
#include "core/flight_assessment.h"

#include <cmath>
#include <vector>

#include "core/sim.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::RotationNear;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

// The flights: the paper's noise (IHDST 5″ per axis, INS 0.01° = 36″ per Euler angle) for 120 s
// at 25 Hz, 3000 epochs, with the IHDST epochs 0.31 of the way between two 100 Hz INS samples.
constexpr double kDurationS = 120;
constexpr double kIhdstSigmaArcsec = 5;
constexpr double kInsSigmaArcsec = 36;
constexpr double kInsFraction = 0.31;
// Slerp at fraction f between two samples with independent noise keeps f² + (1 − f)² of its
// variance.
constexpr double kInterpolatedInsVariance = kInsFraction * kInsFraction + (1 - kInsFraction) * (1 - kInsFraction);
// Per epoch, the residual rotation carries the IHDST noise (3 axes × 5″²) and the INS noise
// mapped to a rotation vector, whose trace is 3σ² whatever the attitude (E·Eᵀ of the Euler-rate
// matrix has trace 3): E|r|² = 3·5² + 3·36²·0.572 ≈ 2300 arcsec², an RMS of 48″.
const double kExpectedResidualRmsArcsec = std::sqrt(3 * kIhdstSigmaArcsec * kIhdstSigmaArcsec +
                                                    3 * kInsSigmaArcsec * kInsSigmaArcsec * kInterpolatedInsVariance);
// The mean of 3000 values of |r|² (about χ² with 3 degrees of freedom, relative σ √(2/3)) has a
// relative σ of 1.5%; its square root half that. 4% on the RMS is over 5σ.
constexpr double kResidualRmsRelativeTolerance = 0.04;
// X and Y from 3000 epochs: each epoch constrains 3 angles with ~48″/√3 = 28″ per axis, so a
// well-excited parameter has σ ≈ 28″/√3000 ≈ 0.5″; allowing the aircraft profile's weakest
// direction to be up to 5 times worse (2.5″), 12″ is about 5σ of it and still 150 times smaller
// than the misalignment of about 0.5° being recovered.
constexpr double kRecoveryToleranceRad = 12 * kArcsecToRad;
// Without noise only the slerp of the true motion between 10 ms INS samples remains
// (½·f(1 − f)·Δt²·|ω̇| < 0.1″ for this profile's turns) and double-precision frame algebra.
constexpr double kNoiseFreeRecoveryToleranceRad = 0.2 * kArcsecToRad;
// χ²/dof of 9,000 − 6 degrees of freedom under the true noise model: 1 ± 0.015 (1σ); 0.08 is 5σ.
constexpr double kChiSquarePerDofTolerance = 0.08;
// σ_τ ≈ 28″ / (|ω| √3000) with the profile's turn rates of a few °/s: some tens of µs. 0.2 ms is
// several σ and a twentieth of the offset.
constexpr double kTimeOffsetToleranceS = 2e-4;

SimulationConfig ShortFlight(uint64_t seed) {
  SimulationConfig c = PaperExperiment(1, seed);
  c.duration_s = kDurationS;
  return c;
}

// The simulator's Earth orientation (none: UT1 − UTC = 0, no polar motion) stated explicitly.
const EarthOrientationProvider& ZeroEop() {
  static const EarthOrientationProvider eop(nullptr, {.ut1_minus_utc_s = 0.0, .xp_arcsec = 0.0, .yp_arcsec = 0.0});
  return eop;
}

FlightFeed FeedOf(const SimulatedFlight& f) {
  return [&f](FlightAssessment& pass) -> absl::Status {
    RETURN_IF_ERROR(pass.AddIns(std::span<const InsSample>(f.ins)));
    return pass.AddIhdst(std::span<const IhdstSample>(f.ihdst));
  };
}

AssessmentOptions OptionsFor(const SimulationConfig& c) {
  AssessmentOptions o;
  o.estimator.noise = c.noise;  // the MLE weighs by the noise the flight really has
  return o;
}

TEST(AssessFlight, RecoversTheSimulatedInstallationAndMisalignment) {
  const SimulationConfig c = ShortFlight(3);
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  ASSERT_THAT(f, IsOk());
  const absl::StatusOr<AssessmentResult> r = AssessFlight(OptionsFor(c), ZeroEop(), FeedOf(*f));
  ASSERT_THAT(r, IsOk());
  // The truth from the configuration's Euler angles, not from the simulator's output.
  EXPECT_THAT(r->estimate.q_sg, RotationNear(QuaternionFromEuler(c.installation), kRecoveryToleranceRad));
  EXPECT_THAT(r->estimate.q_nnp, RotationNear(QuaternionFromEuler(c.misalignment), kRecoveryToleranceRad));
  EXPECT_EQ(r->estimate.observability, Observability::kOk);
}

TEST(AssessFlight, WithoutNoiseTheRecoveryIsLimitedOnlyByInterpolation) {
  SimulationConfig c = ShortFlight(4);
  c.noise_free = true;
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  ASSERT_THAT(f, IsOk());
  const absl::StatusOr<AssessmentResult> r = AssessFlight(OptionsFor(c), ZeroEop(), FeedOf(*f));
  ASSERT_THAT(r, IsOk());
  EXPECT_THAT(r->estimate.q_sg, RotationNear(QuaternionFromEuler(c.installation), kNoiseFreeRecoveryToleranceRad));
  EXPECT_THAT(r->estimate.q_nnp, RotationNear(QuaternionFromEuler(c.misalignment), kNoiseFreeRecoveryToleranceRad));
}

TEST(AssessFlight, ResidualsAfterCompensationAreTheSensorNoiseAndBeforeAreTheMounting) {
  const SimulationConfig c = ShortFlight(5);
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  ASSERT_THAT(f, IsOk());
  double sum_after_sq = 0, sum_before_sq = 0;
  int64_t epochs = 0, last_t = 0;
  bool ordered = true;
  const absl::StatusOr<AssessmentResult> r =
      AssessFlight(OptionsFor(c), ZeroEop(), FeedOf(*f), [&](const EpochError& e) {
        ordered = ordered && e.t_ns > last_t;
        last_t = e.t_ns;
        sum_after_sq += e.rotation_after.squaredNorm();
        sum_before_sq += e.rotation_before.squaredNorm();
        ++epochs;
      });
  ASSERT_THAT(r, IsOk());
  EXPECT_TRUE(ordered);
  EXPECT_EQ(epochs, r->paired);
  const double rms_after_arcsec = std::sqrt(sum_after_sq / static_cast<double>(epochs)) * kRadToArcsec;
  EXPECT_NEAR(rms_after_arcsec, kExpectedResidualRmsArcsec, kResidualRmsRelativeTolerance * kExpectedResidualRmsArcsec);
  // Before compensation X and Y (each about 0.5°) dominate: at least 0.3° whatever the attitude.
  EXPECT_GT(std::sqrt(sum_before_sq / static_cast<double>(epochs)) * kRadToDeg, 0.3);
  // The summary's per-axis errors agree: after is at the noise level on each axis, well below
  // 48″ = 0.0133° in RMS, and below the before on every axis.
  for (const auto& [before, after] :
       {std::pair{r->before.roll, r->after.roll}, {r->before.pitch, r->after.pitch}, {r->before.yaw, r->after.yaw}}) {
    EXPECT_EQ(after.count, r->paired - r->outliers);
    EXPECT_LT(after.rms * kRadToArcsec, kExpectedResidualRmsArcsec);
    EXPECT_GT(before.rms, 5 * after.rms);
  }
}

TEST(AssessFlight, ACleanFlightHasAnOkVerdictWithItsCountsAndSpan) {
  const SimulationConfig c = ShortFlight(6);
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  ASSERT_THAT(f, IsOk());
  AssessmentOptions o = OptionsFor(c);
  o.time_scale = TimeScale::kTai;
  const absl::StatusOr<AssessmentResult> r = AssessFlight(o, ZeroEop(), FeedOf(*f));
  ASSERT_THAT(r, IsOk());
  EXPECT_EQ(r->verdict.verdict, Verdict::kOk);
  EXPECT_THAT(r->verdict.reasons, IsEmpty());
  EXPECT_FALSE(r->verdict.sigma_scale.has_value());
  // 120 s at 25 Hz, every epoch bracketed by INS samples 10 ms apart: all 3000 pair.
  EXPECT_EQ(f->ihdst.size(), 3000u);
  EXPECT_EQ(r->paired, 3000);
  EXPECT_EQ(r->unpaired, 0);
  // A 5σ gate on Gaussian noise rejects about 1 epoch in 10⁵.
  EXPECT_EQ(r->outliers, 0);
  ASSERT_TRUE(r->first_epoch.has_value() && r->last_epoch.has_value());
  EXPECT_EQ(r->first_epoch->ns, f->ihdst.front().t.ns);
  EXPECT_EQ(r->last_epoch->ns, f->ihdst.back().t.ns);
  EXPECT_EQ(r->time_scale, TimeScale::kTai);
  EXPECT_EQ(r->frame_model, FrameModel::kIau2006);
  EXPECT_EQ(r->estimate.epochs_used, 3000);
  EXPECT_EQ(r->estimate.dof, 3 * 3000 - 6);
  EXPECT_NEAR(r->estimate.ChiSquarePerDof(), 1.0, kChiSquarePerDofTolerance);
}

TEST(AssessFlight, EstimatesAnInsClockOffsetWhenAsked) {
  SimulationConfig c = ShortFlight(7);
  c.ins_time_offset_s = 0.004;
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  ASSERT_THAT(f, IsOk());
  AssessmentOptions o = OptionsFor(c);
  o.estimator.estimate_time_offset = true;
  const absl::StatusOr<AssessmentResult> r = AssessFlight(o, ZeroEop(), FeedOf(*f));
  ASSERT_THAT(r, IsOk());
  EXPECT_TRUE(r->estimate.time_offset_estimated);
  EXPECT_NEAR(r->estimate.time_offset_s, 0.004, kTimeOffsetToleranceS);
  EXPECT_THAT(r->estimate.q_nnp, RotationNear(QuaternionFromEuler(c.misalignment), kRecoveryToleranceRad));
}

TEST(AssessFlight, AFlightWithNothingToPairIsAFailedPreconditionNamingWhatArrived) {
  const FlightFeed empty = [](FlightAssessment&) { return absl::OkStatus(); };
  EXPECT_THAT(AssessFlight(AssessmentOptions(), ZeroEop(), empty),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("no IHDST epoch could be paired with INS samples on both sides within the maximum "
                                 "gap: IHDST no samples, INS no samples")));
  // INS alone: the INS span is named, the IHDST has none.
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(ShortFlight(8), nullptr);
  ASSERT_THAT(f, IsOk());
  const FlightFeed ins_only = [&](FlightAssessment& pass) { return pass.AddIns(std::span<const InsSample>(f->ins)); };
  EXPECT_THAT(AssessFlight(AssessmentOptions(), ZeroEop(), ins_only),
              StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("IHDST no samples, INS 2019-08-20T20:00:00")));
}

TEST(AssessFlight, BadOptionsAreRefusedBeforeAnySampleIsRead) {
  int feeds = 0;
  const FlightFeed counting = [&](FlightAssessment&) {
    ++feeds;
    return absl::OkStatus();
  };
  AssessmentOptions o;
  o.alignment.max_gap_s = 0;
  EXPECT_THAT(AssessFlight(o, ZeroEop(), counting),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("max_gap_s = 0; must be within (0, 10] s")));
  o = AssessmentOptions();
  o.estimator.method = EstimationMethod::kCls;
  o.estimator.estimate_time_offset = true;
  EXPECT_THAT(AssessFlight(o, ZeroEop(), counting),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("estimate_time_offset needs method mle")));
  EXPECT_EQ(feeds, 0);
}

}  // namespace
}  // namespace starref
