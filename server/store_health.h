// store_health.h — whether the store takes writes now, as the commits see it. A failure of the
// store itself (UNAVAILABLE: a full disk, a lost database connection, a locked or read-only
// file; INTERNAL: corruption) starts an episode, logged once with its cause; the first commit
// that succeeds after it ends the episode, logged with how long it lasted and how many writes
// failed. Failures of one write (a deleted session; a lost lease, UNAVAILABLE with
// kLeaseLostPayload) say nothing of the store.
// /readyz answers 503 during an episode, so that a balancer stops sending new work here.
#ifndef STARREF_SERVER_STORE_HEALTH_H_
#define STARREF_SERVER_STORE_HEALTH_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"

namespace starref {

class StoreHealth {
 public:
  using Clock = std::chrono::steady_clock;
  // `log` takes each line (without "starref-server: "); by default stderr.
  explicit StoreHealth(std::function<void(const std::string&)> log = nullptr,
                       std::function<Clock::time_point()> now = Clock::now);

  // The outcome of one commit (of a group or of a write alone).
  void Observe(const absl::Status& commit);
  // OK, or UNAVAILABLE naming the cause and since when writes fail.
  absl::Status WritesSucceed() const;

 private:
  struct Episode {
    Clock::time_point since;
    absl::Status cause;
    uint64_t failed = 0;
  };
  std::function<void(const std::string&)> log_;
  std::function<Clock::time_point()> now_;
  mutable std::mutex mu_;
  std::optional<Episode> episode_;
};

}  // namespace starref

#endif  // STARREF_SERVER_STORE_HEALTH_H_
