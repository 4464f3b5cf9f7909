// auth_throttle.h — failed authentication, limited per source address on both faces.
//
// Each address may fail `burst` times, refilled at `failures_per_second`. Past that it is
// throttled: a request from it is answered RESOURCE_EXHAUSTED ("…; retry in S s": 429 with
// Retry-After over HTTP) whatever its token, so that guesses come no faster than the refill,
// except that a principal that already authenticated from that address in the last hour is
// still served: a ground station behind the same NAT as a guesser goes on. A station that first
// connects during an attack waits it out (its client retries on the hint).
//
// Failures are counted by cause (starref_auth_failures_total) and logged at most once per
// address every 10 s, with how many and why; never the token.
#ifndef STARREF_SERVER_AUTH_THROTTLE_H_
#define STARREF_SERVER_AUTH_THROTTLE_H_

#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/access.h"

namespace starref {

class AuthThrottle {
 public:
  using Clock = std::chrono::steady_clock;
  struct Options {
    double burst = 20;
    double failures_per_second = 1;
    std::chrono::seconds remember_good{3600};
    std::chrono::seconds log_every{10};
    size_t max_addresses = 65536;  // past it, the addresses idle longest are forgotten
  };
  explicit AuthThrottle(const Authenticator* auth);
  AuthThrottle(const Authenticator* auth, Options options, std::function<void(const std::string&)> log,
               std::function<Clock::time_point()> now);

  // The caller from `address` (an IP address, no port) with this authorization, or why not.
  absl::StatusOr<Principal> Authenticate(absl::string_view address, std::optional<absl::string_view> authorization);

 private:
  struct Source {
    double allowance = 0;
    Clock::time_point refilled, last_seen, last_logged{};
    std::map<std::string, Clock::time_point> good;  // principal -> last success
    std::map<std::string, uint64_t> unlogged;       // cause -> failures not yet logged
  };
  void Forget(Clock::time_point now);
  void MaybeLog(const std::string& address, Source& s, Clock::time_point now, bool throttled);

  const Authenticator* auth_;
  Options options_;
  std::function<void(const std::string&)> log_;
  std::function<Clock::time_point()> now_;
  std::mutex mu_;
  std::unordered_map<std::string, Source> sources_;
};

// The address part of a gRPC peer ("ipv4:127.0.0.1:5000" -> "127.0.0.1", "ipv6:[::1]:5000" -> "::1").
std::string PeerAddress(absl::string_view grpc_peer);

}  // namespace starref

#endif  // STARREF_SERVER_AUTH_THROTTLE_H_
