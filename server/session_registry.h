// session_registry.h — the server's sessions by id, with a limit on how many may exist.
#ifndef STARREF_SERVER_SESSION_REGISTRY_H_
#define STARREF_SERVER_SESSION_REGISTRY_H_

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/flight_session.h"

namespace starref {

class SessionRegistry {
 public:
  SessionRegistry(size_t max_sessions, const EopTable* server_table,
                  size_t max_session_samples = FlightSession::kDefaultMaxSamples)
      : max_sessions_(max_sessions), server_table_(server_table), max_session_samples_(max_session_samples) {}

  // RESOURCE_EXHAUSTED at the limit; INVALID_ARGUMENT for a bad configuration.
  absl::StatusOr<std::shared_ptr<FlightSession>> Create(const v1::SessionConfig& config);
  // NOT_FOUND naming the id.
  absl::StatusOr<std::shared_ptr<FlightSession>> Get(const std::string& id) const;
  absl::Status Delete(const std::string& id);
  // Sessions in id order after `after` (exclusive), at most `limit`.
  std::vector<std::shared_ptr<FlightSession>> List(const std::string& after, size_t limit) const;

 private:
  mutable std::mutex mu_;
  size_t max_sessions_;
  const EopTable* server_table_;
  size_t max_session_samples_;
  std::map<std::string, std::shared_ptr<FlightSession>> sessions_;
  uint64_t counter_ = 0;
};

}  // namespace starref

#endif  // STARREF_SERVER_SESSION_REGISTRY_H_
