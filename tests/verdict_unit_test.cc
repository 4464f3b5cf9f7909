// Tests of core/verdict: each check on its own, from estimates built to pass all but it, and the
// chi-square fit of the estimator itself against the noise the epochs were made with (core/sim,
// seeded).
#include "core/verdict.h"

#include <cmath>

#include "core/sim.h"
#include "core/units.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

constexpr int64_t kDay = 86'400'000'000'000;
// 22,497 degrees of freedom: χ²/dof has a relative σ of √(2/22497) = 0.0094; 5% is over 5σ.
constexpr double kChiSquarePerDofRelative = 0.05;

// An estimate that passes every check: 7,500 epochs, chi2/dof 1, Y of 0.5°, observable.
Estimate Good() {
  Estimate e;
  e.q_nnp = ExpSo3(Eigen::Vector3d(0.5, 0.2, 0.1).normalized() * 0.5 * kDegToRad);
  e.epochs_used = 7500;
  e.dof = 3 * 7500 - 6;
  e.chi2 = static_cast<double>(e.dof);
  e.observability = Observability::kOk;
  e.sigma_ratio = 2;
  e.sigma_worst_rad = 1e-5;
  return e;
}

struct Fixture {
  Estimate estimate = Good();
  EopTable table = *EopTable::FromRows({{.mjd = 57023}, {.mjd = 59912}}, "c04");  // 2015-01-01 … 2022-11-29
  EarthOrientationProvider eop{&table, {}};
  VerdictInputs in;
  Fixture() {
    in.estimate = &estimate;
    in.paired = 7500;
    in.eop = &eop;
    in.first_epoch = TaiTime{(58715 - kMjdTaiEpoch) * kDay};  // 2019-08-20
    in.last_epoch = TaiTime{in.first_epoch->ns + 300'000'000'000};
  }
  VerdictReport Judge() const { return JudgeAssessment(in, VerdictThresholds{}); }
};

TEST(Verdict, ACleanAssessmentIsOkWithNoReason) {
  Fixture f;
  const VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kOk);
  EXPECT_THAT(r.reasons, IsEmpty());
  EXPECT_FALSE(r.sigma_scale.has_value());
}

TEST(Verdict, AFitFarAboveTheNoiseModelIsSuspectAndScalesSigma) {
  Fixture f;
  f.estimate.chi2 = 36 * static_cast<double>(f.estimate.dof);
  const VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kSuspect);
  ASSERT_EQ(r.reasons.size(), 1u);
  EXPECT_THAT(r.reasons[0], HasSubstr("chi2/dof = 36 over 22494 degrees of freedom exceeds --max-chi2-per-dof 4"));
  EXPECT_THAT(r.reasons[0], HasSubstr("the noise model"));
  ASSERT_TRUE(r.sigma_scale.has_value());
  EXPECT_DOUBLE_EQ(*r.sigma_scale, 6);
}

TEST(Verdict, AFitFarBelowIsANoteNotASuspicion) {
  Fixture f;
  f.estimate.chi2 = 0.1 * static_cast<double>(f.estimate.dof);
  const VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kOk);
  EXPECT_THAT(r.notes, ElementsAre(HasSubstr("sigma is conservative")));
}

TEST(Verdict, ManyOutliersAreSuspectAndAFoundClockOffsetComesFirst) {
  Fixture f;
  f.estimate.past_gate = 750;
  VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kSuspect);
  EXPECT_THAT(r.reasons, ElementsAre(HasSubstr("750 of 7500 paired epochs (10.0%) fail the 5-sigma gate")));
  f.in.clock_search = ClockOffsetFound{.tau_s = 0.35, .correlation = 0.98, .overlap = 10000};
  r = f.Judge();
  ASSERT_EQ(r.reasons.size(), 2u);
  EXPECT_THAT(r.reasons[0], HasSubstr("the INS clock appears 0.350 s behind the tracker's"));
  EXPECT_THAT(r.reasons[0], HasSubstr("rerun with --estimate-time-offset"));
  EXPECT_THAT(r.reasons[1], HasSubstr("likely causes, in order: the INS clock offset (0.350 s"));
  // A weak correlation names nothing.
  f.in.clock_search->correlation = 0.3;
  EXPECT_THAT(f.Judge().reasons[0], HasSubstr("outliers:"));
}

TEST(Verdict, EveryEpochPastTheGateIsSaidSo) {
  Fixture f;
  f.estimate.gate_rejected_all = true;
  EXPECT_THAT(f.Judge().reasons, ElementsAre(HasSubstr("every one of the 7500 epochs fails the 5-sigma gate")));
}

TEST(Verdict, ALargeMisalignmentOfTimesReadInTheWrongScaleNamesTheScale) {
  Fixture f;
  f.estimate.q_nnp = ExpSo3(Eigen::Vector3d(-4.36, -0.10, -1.76) * kDegToRad);
  // POSIX seconds of 2019-08-20 read as GPS: 2029-08-24, far past the table.
  const int64_t posix = (58715 - kMjdPosixEpoch) * kDay;
  f.in.first_epoch = *ToTai(TimeScale::kGps, posix, nullptr);
  f.in.last_epoch = TaiTime{f.in.first_epoch->ns + 300'000'000'000};
  const VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kSuspect);
  ASSERT_EQ(r.reasons.size(), 2u);
  EXPECT_THAT(r.reasons[0], HasSubstr("misalignment: 4.7 deg exceeds --max-misalignment-deg 2"));
  EXPECT_THAT(r.reasons[0], HasSubstr("these times read as GPS fall on 2029-08-23; read as UTC (POSIX) they fall on "
                                      "2019-08-20, inside the Earth orientation table: check --time-scale"));
  EXPECT_THAT(r.reasons[1], HasSubstr("Earth orientation: the flight (2029-08-23 to 2029-08-24) reaches 2460 days"));
}

TEST(Verdict, NoEarthOrientationIsSuspectButAConstantUt1Is) {
  Fixture f;
  EarthOrientationProvider none(nullptr, {});
  f.in.eop = &none;
  EXPECT_THAT(f.Judge().reasons, ElementsAre(HasSubstr("Earth orientation: none given, so UT1-UTC = 0")));
  EarthOrientationProvider dut1(nullptr, {.ut1_minus_utc_s = -0.2});
  f.in.eop = &dut1;
  EXPECT_EQ(f.Judge().verdict, Verdict::kOk);
}

TEST(Verdict, AnUncertainOrOutOfRangeTimeOffsetIsSuspect) {
  Fixture f;
  f.in.estimate_time_offset = true;
  f.in.time_offset_search_s = 1;
  f.estimate.time_offset_estimated = true;
  f.estimate.time_offset_s = 0.2;
  f.estimate.time_offset_sigma_s = 3e-5;
  EXPECT_EQ(f.Judge().verdict, Verdict::kOk);
  f.estimate.time_offset_sigma_s = 2e-3;
  EXPECT_THAT(f.Judge().reasons, ElementsAre(HasSubstr("its sigma 2 ms exceeds --max-time-offset-sigma-s")));
  f.estimate.time_offset_sigma_s = 3e-5;
  f.estimate.time_offset_s = -1.4;
  EXPECT_THAT(f.Judge().reasons, ElementsAre(HasSubstr("-1.4000 s lies outside the search range of +-1 s")));
}

TEST(Verdict, TooFewEpochsAreSuspect) {
  Fixture f;
  f.in.paired = 4;
  f.estimate.epochs_used = 4;
  f.estimate.dof = 6;
  f.estimate.chi2 = 5;
  EXPECT_THAT(f.Judge().reasons, ElementsAre(HasSubstr("epochs: 4 paired, fewer than --min-epochs 100")));
}

TEST(Verdict, WeakObservabilityIsNotObservableAndTheSizeOfYIsNotJudged) {
  Fixture f;
  f.estimate.observability = Observability::kWeak;
  f.estimate.q_nnp = ExpSo3(Eigen::Vector3d(0, 0, 7) * kDegToRad);  // an undetermined common yaw
  const VerdictReport r = f.Judge();
  EXPECT_EQ(r.verdict, Verdict::kNotObservable);
  EXPECT_THAT(r.reasons, ElementsAre(HasSubstr("observability: OBSERVABILITY_WEAK")));
}

// The estimator's own chi-square: about 1 when the epochs carry the declared noise, about k² when
// they carry k times it.
TEST(Fit, ChiSquarePerDegreeOfFreedomMeasuresTheNoiseAgainstTheDeclaredModel) {
  for (double k : {1.0, 3.0}) {
    SCOPED_TRACE(k);
    SimulationConfig c = PaperExperiment(1, 12);
    c.noise.ihdst_cross_rad *= k;
    c.noise.ihdst_about_rad *= k;
    c.noise.ins_euler_rad *= k;
    DecouplingEstimator estimator({.noise = PaperExperiment(1, 12).noise, .outlier_sigma = std::nullopt});
    // The epochs carry the INS covariance they were made with: put back the declared one.
    std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
    for (EstimationEpoch& e : epochs) {
      for (float& v : e.ins_cov) v /= static_cast<float>(k * k);
    }
    estimator.AddEpochs(epochs);
    const absl::StatusOr<Estimate> e = estimator.Solve();
    ASSERT_THAT(e, IsOk());
    EXPECT_EQ(e->dof, 3 * e->epochs_used - 6);
    // 22,497 degrees of freedom: chi2/dof has a standard deviation of 0.0094.
    EXPECT_NEAR(e->ChiSquarePerDof(), k * k, kChiSquarePerDofRelative * k * k);
  }
}

TEST(Fit, WhenEveryEpochFailsTheGateNoneIsRejectedAndTheEstimateSaysSo) {
  SimulationConfig c = PaperExperiment(1, 13);
  c.noise.ins_euler_rad *= 100;
  DecouplingEstimator estimator({.noise = PaperExperiment(1, 13).noise, .outlier_sigma = 5});
  std::vector<EstimationEpoch> epochs = SimulateEpochs(c);
  for (EstimationEpoch& e : epochs) {
    for (float& v : e.ins_cov) v /= 10000.0f;
  }
  estimator.AddEpochs(epochs);
  const absl::StatusOr<Estimate> e = estimator.Solve();
  ASSERT_THAT(e, IsOk());
  EXPECT_TRUE(e->gate_rejected_all);
  EXPECT_EQ(e->outliers, 0);
  EXPECT_GT(e->ChiSquarePerDof(), 1000);
}

}  // namespace
}  // namespace starref
