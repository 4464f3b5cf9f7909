// Tests of server/rate_limiter: a token bucket per principal that starts full, holds one second
// of the rate, refills continuously, refuses a batch whole and says how long to wait. Every time
// point is given explicitly, so no test depends on the wall clock.
#include "server/rate_limiter.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace starref {
namespace {

using ::testing::DoubleNear;
using ::testing::Eq;
using ::testing::Optional;

using Clock = RateLimiter::Clock;
using std::chrono::milliseconds;
using std::chrono::seconds;

// The rates and times below are chosen so that every token count and wait is a short sum of
// binary fractions (64 per second, quarter and eighth seconds): exact in double, so the only
// error is the rounding of a nanosecond count divided by 1e9, far below a picosecond.
constexpr double kWaitToleranceS = 1e-12;

const Clock::time_point kT0 = Clock::time_point() + seconds(1000);

TEST(RateLimiter, AFreshBucketHoldsExactlyOneSecondOfTheRate) {
  RateLimiter limiter(64);
  EXPECT_EQ(limiter.Take("alice", 64, kT0), std::nullopt);
  // Empty now: one more sample is 1/64 s away.
  EXPECT_THAT(limiter.Take("alice", 1, kT0), Optional(DoubleNear(1.0 / 64, kWaitToleranceS)));
}

TEST(RateLimiter, RefillsInProportionToTheTimePassed) {
  RateLimiter limiter(64);
  ASSERT_EQ(limiter.Take("alice", 64, kT0), std::nullopt);
  // A quarter second gives back 16 tokens, no more.
  EXPECT_EQ(limiter.Take("alice", 16, kT0 + milliseconds(250)), std::nullopt);
  EXPECT_THAT(limiter.Take("alice", 1, kT0 + milliseconds(250)), Optional(DoubleNear(1.0 / 64, kWaitToleranceS)));
  // Half a second more: 32.
  EXPECT_EQ(limiter.Take("alice", 32, kT0 + milliseconds(750)), std::nullopt);
  EXPECT_THAT(limiter.Take("alice", 1, kT0 + milliseconds(750)), Optional(DoubleNear(1.0 / 64, kWaitToleranceS)));
}

TEST(RateLimiter, IdleTimeFillsTheBucketToOneSecondOfTheRateAndNoFurther) {
  RateLimiter limiter(64);
  ASSERT_EQ(limiter.Take("alice", 64, kT0), std::nullopt);
  // Ten idle seconds would be 640 tokens uncapped; the bucket holds 64.
  const Clock::time_point later = kT0 + seconds(10);
  EXPECT_EQ(limiter.Take("alice", 64, later), std::nullopt);
  EXPECT_THAT(limiter.Take("alice", 32, later), Optional(DoubleNear(0.5, kWaitToleranceS)));
}

TEST(RateLimiter, TheReportedWaitIsExactlyEnoughAndARefusalTakesNothing) {
  RateLimiter limiter(64);
  ASSERT_EQ(limiter.Take("alice", 48, kT0), std::nullopt);  // 16 left
  // 40 wanted, 16 there: (40 − 16) / 64 = 0.375 s.
  EXPECT_THAT(limiter.Take("alice", 40, kT0), Optional(DoubleNear(0.375, kWaitToleranceS)));
  // A quarter second on: 16 + 16 = 32 there, (40 − 32) / 64 = 0.125 s to go, so the refusal
  // above consumed nothing.
  EXPECT_THAT(limiter.Take("alice", 40, kT0 + milliseconds(250)), Optional(DoubleNear(0.125, kWaitToleranceS)));
  // At the instant first reported, the batch fits, and it empties the bucket.
  EXPECT_EQ(limiter.Take("alice", 40, kT0 + milliseconds(375)), std::nullopt);
  EXPECT_THAT(limiter.Take("alice", 1, kT0 + milliseconds(375)), Optional(DoubleNear(1.0 / 64, kWaitToleranceS)));
}

TEST(RateLimiter, EachCallerHasABucketOfItsOwn) {
  RateLimiter limiter(64);
  ASSERT_EQ(limiter.Take("alice", 64, kT0), std::nullopt);
  // Alice's empty bucket does not touch Bob's, first seen at the same instant.
  EXPECT_EQ(limiter.Take("bob", 64, kT0), std::nullopt);
  EXPECT_THAT(limiter.Take("bob", 8, kT0), Optional(DoubleNear(0.125, kWaitToleranceS)));
  // Nor do Bob's calls refill or drain Alice's: after 0.25 s she has 16, as if alone.
  EXPECT_THAT(limiter.Take("alice", 24, kT0 + milliseconds(250)), Optional(DoubleNear(0.125, kWaitToleranceS)));
  EXPECT_EQ(limiter.Take("alice", 16, kT0 + milliseconds(250)), std::nullopt);
  // Names are compared whole, not by prefix.
  EXPECT_EQ(limiter.Take("alice2", 64, kT0 + milliseconds(250)), std::nullopt);
}

TEST(RateLimiter, ARateOfZeroLimitsNothing) {
  RateLimiter limiter(0);
  EXPECT_EQ(limiter.rate(), 0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(limiter.Take("alice", 1e12, kT0), std::nullopt);
  }
  EXPECT_EQ(limiter.Take("bob", 1, kT0), std::nullopt);
}

TEST(RateLimiter, MoreThanABucketNeverFitsAndSaysSo) {
  RateLimiter limiter(64);
  // 65 can never be taken at once, however long the caller waits: an infinite wait, not a finite
  // one that would have it retry forever.
  EXPECT_THAT(limiter.Take("alice", 65, kT0), Optional(Eq(std::numeric_limits<double>::infinity())));
  EXPECT_THAT(limiter.Take("alice", 65, kT0 + seconds(3600)), Optional(Eq(std::numeric_limits<double>::infinity())));
  // Those refusals took nothing: the full bucket is still there.
  EXPECT_EQ(limiter.Take("alice", 64, kT0 + seconds(3600)), std::nullopt);
  // A batch of exactly one second's allowance fits in a full bucket and has a finite wait
  // otherwise.
  EXPECT_THAT(limiter.Take("alice", 64, kT0 + seconds(3600)), Optional(DoubleNear(1.0, kWaitToleranceS)));
}

TEST(RateLimiter, AnInstantOlderThanTheLastUpdateRefillsNothingAndTakesNothingAway) {
  // Two streams of one caller read the clock before the lock: the second may arrive with an
  // older time point. The bucket, full as of kT0 + 10 s, must stay full.
  RateLimiter limiter(64);
  ASSERT_EQ(limiter.Take("alice", 32, kT0), std::nullopt);
  ASSERT_EQ(limiter.Take("alice", 0, kT0 + seconds(10)), std::nullopt);  // full again: 64
  EXPECT_EQ(limiter.Take("alice", 64, kT0 + milliseconds(9900)), std::nullopt);
  // And the bucket's time did not move back: a quarter second after kT0 + 10 s refills 16.
  EXPECT_EQ(limiter.Take("alice", 16, kT0 + milliseconds(10250)), std::nullopt);
  EXPECT_THAT(limiter.Take("alice", 1, kT0 + milliseconds(10250)), Optional(DoubleNear(1.0 / 64, kWaitToleranceS)));
}

}  // namespace
}  // namespace starref
