#include "server/session_registry.h"

#include "server/metrics.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <random>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "google/protobuf/util/message_differencer.h"
#include "server/access.h"

namespace starref {

namespace {

constexpr auto kFollowEvery = std::chrono::milliseconds(500);
constexpr auto kTakeoverPoll = std::chrono::milliseconds(100);

absl::Status NoSuchSession(const std::string& id) {
  return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
}

// The id of the session a CreateSession with `request_id` makes for `owner`: "r" and 32 hex
// digits, which never collide with the counted ids ("s0000000042-…").
std::string KeyedSessionId(const std::string& owner, const std::string& request_id) {
  return "r" + Sha256Hex(absl::StrCat(owner.size(), ":", owner, request_id)).substr(0, 32);
}

// The session an earlier create with the same request id made: it, if it was made for the same
// configuration.
absl::StatusOr<std::shared_ptr<FlightSession>> SameRequest(std::shared_ptr<FlightSession> existing,
                                                           const v1::SessionConfig& config,
                                                           const std::string& request_id) {
  // A retry is created at another instant: the same request whatever its created_utc.
  v1::SessionConfig existing_config = existing->config(), retried_config = config;
  existing_config.clear_created_utc();
  retried_config.clear_created_utc();
  if (!google::protobuf::util::MessageDifferencer::Equals(existing_config, retried_config)) {
    return absl::AlreadyExistsError(absl::StrFormat(
        "request_id = \"%s\" made session %s with another configuration; send a new request_id for a new session",
        absl::CHexEscape(request_id), existing->id()));
  }
  return existing;
}

// This server's copy, writable: created here or taken over under a lease not lost since.
bool Held(const FlightSession& s) { return !s.follower() && s.lease_epoch() > 0 && !s.lease_lost(); }

}  // namespace

SessionRegistry::SessionRegistry(CommitQueue* queue, size_t max_sessions, const EopTable* server_table,
                                 size_t max_session_samples)
    : queue_(queue),
      shared_(queue->store()->shared()),
      max_sessions_(max_sessions),
      server_table_(server_table),
      max_session_samples_(max_session_samples) {
  if (shared_) sync_thread_ = std::thread([this] { SyncLoop(); });
}

SessionRegistry::~SessionRegistry() { StopSync(); }

void SessionRegistry::StopSync() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  if (sync_thread_.joinable()) sync_thread_.join();
}

void SessionRegistry::SyncLoop() {
  while (true) {
    std::vector<std::shared_ptr<FlightSession>> watched, held;
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (stop_cv_.wait_for(lock, kFollowEvery, [&] { return stopping_; })) return;
    }
    // This server's idle copies that another server has taken since: they (and their watchers)
    // follow the new writer from now on, and no longer count as this server's.
    const absl::StatusOr<std::map<std::string, uint64_t>> epochs = queue_->store()->LeaseEpochs();
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [id, s] : sessions_) {
        if (!epochs.ok() || !Held(*s) || s->streaming() || s->finalized()) continue;
        if (auto now = epochs->find(id); now != epochs->end() && now->second > s->lease_epoch()) {
          s->BecomeFollower();
          followed_.push_back(s);
        }
      }
      std::erase_if(followed_, [](const std::weak_ptr<FlightSession>& w) { return w.expired(); });
      for (const std::weak_ptr<FlightSession>& w : followed_) {
        if (std::shared_ptr<FlightSession> s = w.lock(); s && s->watched()) watched.push_back(std::move(s));
      }
      // A copy fenced by another server's takeover is of no more use (a read loads it again).
      std::erase_if(sessions_, [](const auto& entry) { return entry.second->lease_lost(); });
      for (const auto& [id, s] : sessions_) {
        if (Held(*s)) held.push_back(s);
      }
    }
    // The last estimate of a stream that has gone quiet reaches the store too.
    for (const std::shared_ptr<FlightSession>& s : held) s->FlushSnapshot();
    for (const std::shared_ptr<FlightSession>& s : watched) {
      absl::StatusOr<std::optional<StoredSession>> stored = queue_->store()->LoadSession(s->id());
      if (!stored.ok()) continue;
      if (stored->has_value()) {
        (void)s->Observe(**stored);
      } else {
        s->EndWatches(absl::NotFoundError(absl::StrFormat("session %s was deleted", s->id())));
      }
    }
  }
}

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::FollowLocked(const StoredSession& stored) {
  if (auto it = sessions_.find(stored.session_id); it != sessions_.end()) {
    const std::shared_ptr<FlightSession>& s = it->second;
    // This server's copy has seen every write while no other server has taken the lease since
    // (epochs only grow: a read older than the copy's own takeover does not replace it).
    if (Held(*s) && stored.lease_epoch <= s->lease_epoch()) return s;
    if (s->follower() && !stored.summary) {
      RETURN_IF_ERROR(s->Observe(stored));
      return s;
    }
  }
  ASSIGN_OR_RETURN(std::unique_ptr<FlightSession> restored,
                   FlightSession::Restore(stored, server_table_, queue_, max_session_samples_, /*follow=*/true));
  std::shared_ptr<FlightSession> s(std::move(restored));
  if (s->follower()) followed_.push_back(s);
  sessions_[s->id()] = s;
  return s;
}

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::Lease(const std::string& id) {
  if (!shared_) return Get(id);
  SessionStore* store = queue_->store();
  // A lease the last holder no longer renews (it finished, moved, or died) ends within one lease:
  // wait that long rather than send the client away. One renewed all along stays where it is.
  const auto give_up = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<int64_t>(store->lease_seconds() * 1000) + 500);
  std::shared_ptr<std::mutex> takeover_mu;
  {
    std::lock_guard<std::mutex> lock(mu_);
    std::shared_ptr<std::mutex>& m = takeover_mu_[id];
    if (m == nullptr) m = std::make_shared<std::mutex>();
    takeover_mu = m;
  }
  while (true) {
    std::unique_lock<std::mutex> one_takeover(*takeover_mu);  // one takeover of this session at a time
    std::shared_ptr<FlightSession> mine;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (auto it = sessions_.find(id); it != sessions_.end() && Held(*it->second)) mine = it->second;
    }
    // Ours as far as this server knows; the store says whether another server took it since.
    absl::StatusOr<uint64_t> epoch = store->TakeLease(id, mine ? mine->lease_epoch() : 0);
    if (mine && epoch.ok() && *epoch == mine->lease_epoch()) return mine;
    if (!epoch.ok()) {
      if (!absl::IsUnavailable(epoch.status()) || std::chrono::steady_clock::now() >= give_up) return epoch.status();
      one_takeover.unlock();
      std::this_thread::sleep_for(kTakeoverPoll);
      continue;
    }
    ASSIGN_OR_RETURN(const std::optional<StoredSession> stored, store->LoadSession(id));
    if (!stored) return NoSuchSession(id);
    // Everything stored before the lease changed hands is replayed; what the last holder may
    // still try to write is refused by the store (its epoch is old).
    ASSIGN_OR_RETURN(std::unique_ptr<FlightSession> restored,
                     FlightSession::Restore(*stored, server_table_, queue_, max_session_samples_));
    restored->HoldLease(*epoch);
    // A replay longer than a lease may have lost it meanwhile: renew before anything is written.
    absl::StatusOr<uint64_t> still = store->TakeLease(id, *epoch);
    if (!still.ok() || *still != *epoch) continue;
    std::shared_ptr<FlightSession> s(std::move(restored));
    if (Metrics* m = Metrics::Installed()) m->LeaseTakenOver();
    const v1::Session d = s->Describe();
    std::fprintf(stderr, "%s",
                 absl::StrFormat("starref-server: took over session %s (lease epoch %d; %d IHDST and "
                                 "%d INS samples replayed)\n",
                                 id, *epoch, d.ihdst_samples(), d.ins_samples())
                     .c_str());
    std::lock_guard<std::mutex> lock(mu_);
    sessions_[id] = s;
    return s;
  }
}

std::map<std::string, double> SessionRegistry::CountByState() const {
  std::vector<std::shared_ptr<FlightSession>> held;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& [id, s] : sessions_) held.push_back(s);
  }
  std::map<std::string, double> by_state{{"active", 0}, {"finalized", 0}};
  for (const std::shared_ptr<FlightSession>& s : held) {
    by_state[s->Describe().state() == v1::SESSION_STATE_FINALIZED ? "finalized" : "active"] += 1;
  }
  return by_state;
}

absl::StatusOr<RecoveryReport> SessionRegistry::Recover(int threads) {
  if (shared_) return RecoveryReport{};  // sessions are loaded when asked for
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
                                                                       size_t max_owned,
                                                                       const std::string& request_id) {
  const bool keyed = !request_id.empty();
  std::string id = keyed ? KeyedSessionId(config.owner(), request_id) : "";
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (keyed) {
      // The same request still being created (a retry that overtook its first attempt): its outcome.
      keyed_created_.wait(lock, [&] { return creating_keyed_.count(id) == 0; });
      if (auto it = sessions_.find(id); it != sessions_.end()) return SameRequest(it->second, config, request_id);
    }
    // On a shared store, the sessions this server writes (it only shows the others).
    const size_t held = shared_ ? static_cast<size_t>(std::count_if(sessions_.begin(), sessions_.end(),
                                                                    [](const auto& e) { return Held(*e.second); }))
                                : sessions_.size();
    if (held + creating_ >= max_sessions_) {
      return absl::ResourceExhaustedError(
          absl::StrFormat("the server holds %d sessions, its limit (--max-sessions); finalise and delete some", held));
    }
    if (max_owned > 0) {
      size_t owned = 0;
      for (const auto& [sid, s] : sessions_) {
        owned += s->config().owner() == config.owner() && (!shared_ || Held(*s)) ? 1 : 0;
      }
      if (owned >= max_owned) {
        return absl::ResourceExhaustedError(
            absl::StrFormat("principal %s holds %d sessions, its limit (--max-sessions-per-principal); delete some",
                            config.owner(), owned));
      }
    }
    // Ids sort by creation (for paging) and are not guessable.
    thread_local std::mt19937_64 rng(std::random_device{}());
    if (!keyed) id = absl::StrFormat("s%010d-%016x", ++counter_, rng());
    if (keyed) creating_keyed_.insert(id);
    ++creating_;
  }
  const auto release = [&] {
    {
      std::lock_guard<std::mutex> lock(mu_);
      --creating_;
      creating_keyed_.erase(id);
    }
    keyed_created_.notify_all();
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
    // Created by another server of a shared store, or before a restart that Recover missed.
    if (keyed && absl::IsAlreadyExists(stored)) {
      ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> existing, Get(id));
      return SameRequest(std::move(existing), config, request_id);
    }
    return stored;
  }
  std::shared_ptr<FlightSession> shared(std::move(*session));
  if (shared_) shared->HoldLease(1);  // the store gave its creator the first lease
  {
    std::lock_guard<std::mutex> lock(mu_);
    --creating_;
    creating_keyed_.erase(id);
    sessions_[id] = shared;
  }
  keyed_created_.notify_all();
  return shared;
}

absl::StatusOr<std::shared_ptr<FlightSession>> SessionRegistry::Get(const std::string& id) {
  if (!shared_) {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = sessions_.find(id);
    if (it == sessions_.end()) return NoSuchSession(id);
    return it->second;
  }
  // Another server may have written, finalised or deleted it since: read it again.
  ASSIGN_OR_RETURN(const std::optional<StoredSession> stored, queue_->store()->LoadSession(id));
  std::lock_guard<std::mutex> lock(mu_);
  if (!stored) {
    sessions_.erase(id);
    return NoSuchSession(id);
  }
  return FollowLocked(*stored);
}

absl::Status SessionRegistry::Delete(const std::string& id) {
  ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, Lease(id));
  session->MarkDeleted(true);  // batches still queued are dropped before they reach the store
  if (absl::Status s = queue_->CommitAndWait(
          {.kind = StoreWrite::Kind::kDeleteSession, .session_id = id, .lease_epoch = session->lease_epoch()});
      !s.ok()) {
    session->MarkDeleted(false);
    return s;
  }
  session->EndWatches(absl::NotFoundError(absl::StrFormat("session %s was deleted", id)));
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(id);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::shared_ptr<FlightSession>>> SessionRegistry::List(const std::string& after,
                                                                                  size_t limit) {
  std::vector<std::shared_ptr<FlightSession>> out;
  if (shared_) {
    ASSIGN_OR_RETURN(const std::vector<StoredSession> stored, queue_->store()->LoadSessions());
    std::lock_guard<std::mutex> lock(mu_);
    for (const StoredSession& s : stored) {
      if (s.session_id <= after) continue;
      if (out.size() == limit) break;
      ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, FollowLocked(s));
      out.push_back(std::move(session));
    }
    return out;
  }
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = sessions_.upper_bound(after); it != sessions_.end() && out.size() < limit; ++it) {
    out.push_back(it->second);
  }
  return out;
}

}  // namespace starref
