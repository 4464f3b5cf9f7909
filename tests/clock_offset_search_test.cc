// Tests of core/clock_offset_search: offsets of tens to hundreds of milliseconds, either sign, are
// found from the angular-rate magnitudes of the tracker and the INS, whatever the installation and
// misalignment, across the phase between the two sampling grids; motion with no rate change tells
// nothing. Flights from core/sim (seeded).
#include "core/clock_offset_search.h"

#include "core/sim.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;

// One bin of the rate-magnitude track (0.02 s): the parabola through the best shift finds τ to about
// 15 ms on a 2-minute flight; the Gauss–Newton refinement does the rest.
constexpr double kBinToleranceS = 0.02;

std::optional<ClockOffsetFound> SearchFlight(const SimulationConfig& c, double range_s) {
  const absl::StatusOr<SimulatedFlight> f = SimulateFlight(c, nullptr);
  EXPECT_THAT(f, IsOk());
  RateMagnitudeTrack track;
  for (const IhdstSample& s : f->ihdst) track.AddIhdst(s.t, s.q_is);
  for (const InsSample& s : f->ins) track.AddIns(s.t, s.q_ng);
  return track.Search(range_s);
}

// To within a bin (20 ms): the Gauss-Newton refinement of τ, whose linearisation holds for tens of
// milliseconds at these rates, takes it from there (tests/verdict_test.py: ±0.5 s to 0.5 ms).
TEST(ClockOffsetSearch, FindsOffsetsOfEitherSignToWithinABin) {
  for (double tau : {-0.7, -0.35, -0.02, 0.0, 0.01, 0.2, 0.5, 0.9}) {
    SCOPED_TRACE(tau);
    SimulationConfig c = PaperExperiment(1, 7);
    c.duration_s = 120;
    c.ins_time_offset_s = tau;
    const std::optional<ClockOffsetFound> found = SearchFlight(c, 1);
    ASSERT_TRUE(found.has_value());
    EXPECT_NEAR(found->tau_s, tau, kBinToleranceS);
    EXPECT_GT(found->correlation, 0.95);
    EXPECT_GT(found->overlap, 5000);
  }
}

TEST(ClockOffsetSearch, IsBlindToTheMountingAndTheGridPhaseAndTheInsRate) {
  SimulationConfig c = PaperExperiment(1, 8);
  c.duration_s = 120;
  c.ins_time_offset_s = 0.27;
  c.installation = {0.4, -1.2, 2.5};  // rad: a tracker mounted far off the INS axes
  c.misalignment = {0.01, -0.02, 0.03};
  c.ins_rate_hz = 200;
  c.ihdst_phase_s = 0.0173;
  const std::optional<ClockOffsetFound> found = SearchFlight(c, 1);
  ASSERT_TRUE(found.has_value());
  EXPECT_NEAR(found->tau_s, 0.27, kBinToleranceS);
}

TEST(ClockOffsetSearch, AnOffsetOutsideTheRangeIsNotFoundInsideIt) {
  SimulationConfig c = PaperExperiment(1, 9);
  c.duration_s = 120;
  c.ins_time_offset_s = 0.6;
  // The best inside ±0.3 s lies at its edge: not an offset found.
  EXPECT_FALSE(SearchFlight(c, 0.3).has_value());
  EXPECT_NEAR(SearchFlight(c, 1)->tau_s, 0.6, kBinToleranceS);
}

TEST(ClockOffsetSearch, ConstantAttitudeTellsNothing) {
  SimulationConfig c = PaperExperiment(1, 10);
  c.duration_s = 60;
  c.profile = SimProfile::kConstant;
  c.ins_time_offset_s = 0.2;
  const std::optional<ClockOffsetFound> found = SearchFlight(c, 1);
  // Only noise to correlate: nothing, or nothing worth using.
  if (found.has_value()) {
    EXPECT_LT(found->correlation, 0.5);
  }
}

}  // namespace
}  // namespace starref
