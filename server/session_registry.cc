#include "server/session_registry.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <random>
#include <thread>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {

absl::StatusOr<RecoveryReport> SessionRegistry::Recover(int threads) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(std::vector<StoredSession> stored, queue_->store()->LoadSessions());
  std::vector<absl::StatusOr<std::unique_ptr<FlightSession>>> restored(stored.size());
  std::atomic<size_t> next{0};
  const auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < stored.size();) {
      restored[i] = FlightSession::Restore(stored[i], server_table_, queue_, max_session_samples_);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  RecoveryReport report;
  std::lock_guard<std::mutex> lock(mu_);
  for (size_t i = 0; i < stored.size(); ++i) {
    if (!restored[i].ok()) {
      return absl::Status(restored[i].status().code(),
                          absl::StrFormat("%s: %s", queue_->store()->Describe(), restored[i].status().message()));
    }
    std::shared_ptr<FlightSession> s(std::move(*restored[i]));
    const v1::Session d = s->Describe();
    ++report.sessions;
    if (d.state() == v1::SESSION_STATE_FINALIZED) {
      ++report.finalized;
    } else {
      ++report.active;
      report.samples += d.ihdst_samples() + d.ins_samples();
    }
    // New ids continue after the highest counter in use ("s0000000042-…").
    uint64_t n = 0;
    if (std::sscanf(s->id().c_str(), "s%lu-", &n) == 1) counter_ = std::max(counter_, n);
    sessions_[s->id()] = std::move(s);
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::Create(const v1::SessionConfig& config,
                                                                       size_t max_owned) {
  std::string id;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (sessions_.size() + creating_ >= max_sessions_) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "the server holds %d sessions, its limit (--max-sessions); finalise and delete some", sessions_.size()));
    }
    if (max_owned > 0) {
      size_t owned = 0;
      for (const auto& [sid, s] : sessions_) owned += s->config().owner() == config.owner() ? 1 : 0;
      if (owned >= max_owned) {
        return absl::ResourceExhaustedError(absl::StrFormat(
            "principal %s holds %d sessions, its limit (--max-sessions-per-principal); delete some", config.owner(),
            owned));
      }
    }
    // Ids sort by creation (for paging) and are not guessable.
    thread_local std::mt19937_64 rng(std::random_device{}());
    id = absl::StrFormat("s%010d-%016x", ++counter_, rng());
    ++creating_;
  }
  const auto release = [&] {
    std::lock_guard<std::mutex> lock(mu_);
    --creating_;
  };
  absl::StatusOr<std::unique_ptr<FlightSession>> session =
      FlightSession::Create(id, config, server_table_, queue_, max_session_samples_);
  if (!session.ok()) {
    release();
    return session.status();
  }
  const absl::Status stored = queue_->CommitAndWait(
      {.kind = StoreWrite::Kind::kCreateSession, .session_id = id, .bytes = config.SerializeAsString()});
  if (!stored.ok()) {
    release();
    return stored;
  }
  std::shared_ptr<FlightSession> shared(std::move(*session));
  std::lock_guard<std::mutex> lock(mu_);
  --creating_;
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
  std::shared_ptr<FlightSession> session;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = sessions_.find(id);
    if (it == sessions_.end()) return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
    session = it->second;
  }
  session->MarkDeleted(true);  // batches still queued are dropped before they reach the store
  if (absl::Status s = queue_->CommitAndWait({.kind = StoreWrite::Kind::kDeleteSession, .session_id = id}); !s.ok()) {
    session->MarkDeleted(false);
    return s;
  }
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(id);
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
