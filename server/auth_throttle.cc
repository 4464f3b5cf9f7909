#include "server/auth_throttle.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "core/checks.h"
#include "core/retry_hint.h"
#include "server/metrics.h"

namespace starref {
namespace {

std::string Cause(std::optional<absl::string_view> authorization) {
  if (!authorization) return "missing";
  if (!absl::StartsWithIgnoreCase(*authorization, "Bearer ")) return "malformed";
  return "unknown_token";
}

}  // namespace

std::string PeerAddress(absl::string_view peer) {
  if (absl::ConsumePrefix(&peer, "ipv4:")) return std::string(peer.substr(0, peer.rfind(':')));
  if (absl::ConsumePrefix(&peer, "ipv6:") && absl::StartsWith(peer, "[")) {
    return std::string(peer.substr(1, peer.find(']') - 1));
  }
  return std::string(peer);
}

AuthThrottle::AuthThrottle(const Authenticator* auth)
    : AuthThrottle(
          auth, Options{},
          [](const std::string& line) {
            std::fprintf(stderr, "starref-server: %s\n", line.c_str());
            std::fflush(stderr);
          },
          Clock::now) {}

AuthThrottle::AuthThrottle(const Authenticator* auth, Options options, std::function<void(const std::string&)> log,
                           std::function<Clock::time_point()> now)
    : auth_(auth), options_(options), log_(std::move(log)), now_(std::move(now)) {}

absl::StatusOr<Principal> AuthThrottle::Authenticate(absl::string_view address,
                                                     std::optional<absl::string_view> authorization) {
  if (auth_ == nullptr || auth_->open()) return Principal{.name = "anonymous", .role = Role::kAdmin};
  absl::StatusOr<Principal> who = auth_->Authenticate(authorization);
  const Clock::time_point now = now_();
  std::lock_guard<std::mutex> lock(mu_);
  auto [it, added] = sources_.try_emplace(std::string(address));
  Source& s = it->second;
  s.last_seen = now;
  if (added) {
    if (sources_.size() > options_.max_addresses) Forget(now);
    s.allowance = options_.burst;
    s.refilled = now;
  }
  s.allowance = std::min(options_.burst, s.allowance + options_.failures_per_second *
                                                          std::chrono::duration<double>(now - s.refilled).count());
  s.refilled = now;
  if (who.ok()) {
    const auto known = s.good.find(who->name);
    const bool recent = known != s.good.end() && now - known->second < options_.remember_good;
    if (s.allowance >= 1 || recent) {
      s.good[who->name] = now;
      return who;
    }
  } else if (s.allowance >= 1) {
    s.allowance -= 1;
    ++s.unlogged[Cause(authorization)];
    if (Metrics* m = Metrics::Installed()) m->AuthFailed(Cause(authorization));
    MaybeLog(it->first, s, now, false);
    return who;
  }
  ++s.unlogged["throttled"];
  if (Metrics* m = Metrics::Installed()) m->AuthFailed("throttled");
  MaybeLog(it->first, s, now, true);
  const double wait_s = std::max(1.0, std::ceil((1 - s.allowance) / options_.failures_per_second));
  return absl::ResourceExhaustedError(absl::StrCat(
      absl::StrFormat("too many failed authentications from %s; this address is throttled", Excerpt(address)),
      RetryInSuffix(wait_s)));
}

void AuthThrottle::MaybeLog(const std::string& address, Source& s, Clock::time_point now, bool throttled) {
  if (s.last_logged != Clock::time_point{} && now - s.last_logged < options_.log_every) return;
  std::vector<std::string> parts;
  uint64_t total = 0;
  for (const auto& [cause, n] : s.unlogged) {
    parts.push_back(absl::StrFormat("%d %s", n, cause));
    total += n;
  }
  log_(absl::StrFormat("authentication: %d failed from %s (%s)%s", total, Excerpt(address),
                       absl::StrJoin(parts, ", "), throttled ? "; throttled: answered 429 / RESOURCE_EXHAUSTED" : ""));
  s.unlogged.clear();
  s.last_logged = now;
}

void AuthThrottle::Forget(Clock::time_point now) {
  // The addresses idle longest go first, down to three quarters of the bound.
  std::vector<std::pair<Clock::time_point, std::string>> by_age;
  for (const auto& [address, s] : sources_) by_age.emplace_back(s.last_seen, address);
  std::sort(by_age.begin(), by_age.end());
  const size_t keep = options_.max_addresses * 3 / 4;
  for (size_t i = 0; i + keep < by_age.size(); ++i) {
    if (by_age[i].first != now) sources_.erase(by_age[i].second);
  }
}

}  // namespace starref
