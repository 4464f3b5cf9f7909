// StoreHealth: one line when the store's writes start failing and one when they succeed again,
// whatever happens in between; failures of one write say nothing of the store.
#include "server/store_health.h"

#include "absl/strings/cord.h"
#include "server/session_store.h"
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace starref {
namespace {

using ::testing::HasSubstr;

class StoreHealthTest : public ::testing::Test {
 protected:
  StoreHealth::Clock::time_point now_{};
  std::vector<std::string> lines_;
  StoreHealth health_{[this](const std::string& line) { lines_.push_back(line); }, [this] { return now_; }};
};

TEST_F(StoreHealthTest, AnEpisodeIsLoggedOnceWhenItStartsAndOnceWhenItEnds) {
  health_.Observe(absl::OkStatus());
  EXPECT_TRUE(health_.WritesSucceed().ok());
  EXPECT_TRUE(lines_.empty());
  health_.Observe(absl::UnavailableError("/data/starref.db: the disk is full"));
  now_ += std::chrono::milliseconds(2500);
  for (int i = 0; i < 9; ++i) health_.Observe(absl::UnavailableError("/data/starref.db: the disk is full"));
  ASSERT_EQ(lines_.size(), 1u);
  EXPECT_THAT(lines_[0], HasSubstr("writes fail: /data/starref.db: the disk is full (UNAVAILABLE)"));
  const absl::Status ready = health_.WritesSucceed();
  EXPECT_EQ(ready.code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(ready.message()), HasSubstr("failed for 2.5 s: /data/starref.db: the disk is full"));
  now_ += std::chrono::milliseconds(1500);
  health_.Observe(absl::OkStatus());
  ASSERT_EQ(lines_.size(), 2u);
  EXPECT_THAT(lines_[1], HasSubstr("succeed again after 4.0 s, in which 10 writes failed"));
  EXPECT_TRUE(health_.WritesSucceed().ok());
  health_.Observe(absl::OkStatus());
  EXPECT_EQ(lines_.size(), 2u);
}

TEST_F(StoreHealthTest, AFailureOfOneWriteIsNoEpisode) {
  health_.Observe(absl::NotFoundError("session_id = \"x\"; no such session"));
  health_.Observe(absl::FailedPreconditionError("the session was finalised meanwhile"));
  absl::Status lost = absl::UnavailableError("session s1: this server no longer holds its lease");
  lost.SetPayload(kLeaseLostPayload, absl::Cord("s1"));
  health_.Observe(lost);
  EXPECT_TRUE(health_.WritesSucceed().ok());
  EXPECT_TRUE(lines_.empty());
  health_.Observe(absl::InternalError("database disk image is malformed"));
  EXPECT_EQ(lines_.size(), 1u);
  EXPECT_FALSE(health_.WritesSucceed().ok());
}

}  // namespace
}  // namespace starref
