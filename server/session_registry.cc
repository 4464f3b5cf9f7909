#include "server/session_registry.h"

#include <random>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::Create(const v1::SessionConfig& config) {
  std::string id;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (sessions_.size() >= max_sessions_) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "the server holds %d sessions, its limit (--max-sessions); finalise and delete some", sessions_.size()));
    }
    // Ids sort by creation (for paging) and are not guessable.
    thread_local std::mt19937_64 rng(std::random_device{}());
    id = absl::StrFormat("s%010d-%016x", ++counter_, rng());
  }
  ASSIGN_OR_RETURN(std::unique_ptr<FlightSession> session, FlightSession::Create(id, config, server_table_, max_session_samples_));
  std::shared_ptr<FlightSession> shared(std::move(session));
  std::lock_guard<std::mutex> lock(mu_);
  sessions_[id] = shared;
  return shared;
}

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::Get(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
  return it->second;
}

absl::Status SessionRegistry::Delete(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (sessions_.erase(id) == 0) {
    return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
  }
  return absl::OkStatus();
}

std::vector<std::shared_ptr<FlightSession>> SessionRegistry::List(const std::string& after, size_t limit) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::shared_ptr<FlightSession>> out;
  for (auto it = sessions_.upper_bound(after); it != sessions_.end() && out.size() < limit; ++it) {
    out.push_back(it->second);
  }
  return out;
}

}  // namespace starref
