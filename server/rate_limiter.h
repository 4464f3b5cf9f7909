// rate_limiter.h — samples per second per principal: a token bucket each, holding at most one
// second of the rate, refilled continuously. A batch that does not fit is refused whole with the
// time after which it would.
#ifndef STARREF_SERVER_RATE_LIMITER_H_
#define STARREF_SERVER_RATE_LIMITER_H_

#include <algorithm>
#include <chrono>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace starref {

class RateLimiter {
 public:
  using Clock = std::chrono::steady_clock;
  // 0: no limit.
  explicit RateLimiter(double per_second) : rate_(per_second) {}

  // nullopt: taken. Otherwise the seconds to wait before this many would be taken (infinite
  // when `n` exceeds a whole second's allowance).
  std::optional<double> Take(const std::string& who, double n, Clock::time_point now = Clock::now()) {
    if (rate_ <= 0) return std::nullopt;
    std::lock_guard<std::mutex> lock(mu_);
    auto [it, fresh] = buckets_.try_emplace(who, Bucket{rate_, now});
    Bucket& b = it->second;
    // Two streams of one caller read the clock before taking the lock, so `now` may be a little
    // older than the bucket's last update: that earlier instant refills nothing.
    if (!fresh && now > b.at) {
      b.tokens = std::min(rate_, b.tokens + rate_ * std::chrono::duration<double>(now - b.at).count());
      b.at = now;
    }
    if (n <= b.tokens) {
      b.tokens -= n;
      return std::nullopt;
    }
    if (n > rate_) return std::numeric_limits<double>::infinity();
    return (n - b.tokens) / rate_;
  }

  double rate() const { return rate_; }

 private:
  struct Bucket {
    double tokens;
    Clock::time_point at;
  };
  double rate_;
  std::mutex mu_;
  std::map<std::string, Bucket> buckets_;
};

}  // namespace starref

#endif  // STARREF_SERVER_RATE_LIMITER_H_
