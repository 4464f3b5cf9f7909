#include "server/store_health.h"

#include <cstdio>

#include "absl/strings/str_format.h"
#include "server/session_store.h"

namespace starref {
namespace {

// A lost lease is UNAVAILABLE too, but says only that another replica writes that session now.
bool StoreItselfFailed(const absl::Status& s) {
  if (s.GetPayload(kLeaseLostPayload).has_value()) return false;
  return s.code() == absl::StatusCode::kUnavailable || s.code() == absl::StatusCode::kInternal;
}

double Seconds(StoreHealth::Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

StoreHealth::StoreHealth(std::function<void(const std::string&)> log, std::function<Clock::time_point()> now)
    : log_(log ? std::move(log)
               : [](const std::string& line) {
                   std::fprintf(stderr, "starref-server: %s\n", line.c_str());
                   std::fflush(stderr);
                 }),
      now_(std::move(now)) {}

void StoreHealth::Observe(const absl::Status& commit) {
  std::string line;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (StoreItselfFailed(commit)) {
      if (episode_) {
        ++episode_->failed;
        return;
      }
      episode_ = Episode{now_(), commit, 1};
      line = absl::StrFormat("store: writes fail: %s (%s); /readyz answers 503 until a write succeeds",
                             commit.message(), absl::StatusCodeToString(commit.code()));
    } else if (commit.ok() && episode_) {
      line = absl::StrFormat("store: writes succeed again after %.1f s, in which %d writes failed (%s)",
                             Seconds(now_() - episode_->since), episode_->failed, episode_->cause.message());
      episode_.reset();
    } else {
      return;
    }
  }
  log_(line);
}

absl::Status StoreHealth::WritesSucceed() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!episode_) return absl::OkStatus();
  return absl::UnavailableError(absl::StrFormat("store writes have failed for %.1f s: %s",
                                                Seconds(now_() - episode_->since), episode_->cause.message()));
}

}  // namespace starref
