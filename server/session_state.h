// session_state.h — a session's life and who writes it, as explicit states with one place each
// that changes them. FlightSession holds one of each under its mutex.
//
//   SessionPhase:  kActive ──BeginFinalizing──▶ kFinalizing ──Finalized──▶ kFinalized
//                     ▲                            │
//                     └─────AbandonFinalizing──────┘   (the assessment or its write failed)
//                  any ──Delete──▶ kDeleted ──Undelete──▶ the phase it left (deletion not committed)
//
//   SessionLease:  kWriter ──Lose──▶ kLeaseLost       (a write refused: another server holds it)
//                  any ──Follow──▶ kFollower ──Hold──▶ kWriter
#ifndef STARREF_SERVER_SESSION_STATE_H_
#define STARREF_SERVER_SESSION_STATE_H_

#include <cstdint>

namespace starref {

enum class SessionPhase { kActive, kFinalizing, kFinalized, kDeleted };

class SessionLifecycle {
 public:
  SessionPhase phase() const { return phase_; }
  bool deleted() const { return phase_ == SessionPhase::kDeleted; }
  bool finalized() const { return phase_ == SessionPhase::kFinalized; }
  // Batches are taken only while active.
  bool takes_batches() const { return phase_ == SessionPhase::kActive; }

  // No more batches; those in flight are finished first. Idempotent while finalizing; false (no
  // change) from any other phase.
  bool BeginFinalizing() {
    if (phase_ == SessionPhase::kActive) phase_ = SessionPhase::kFinalizing;
    return phase_ == SessionPhase::kFinalizing;
  }
  void AbandonFinalizing() {
    if (phase_ == SessionPhase::kFinalizing) phase_ = SessionPhase::kActive;
  }
  // Its summary is stored: by this server, or found stored (a restart, another server's write).
  void Finalized() {
    if (phase_ != SessionPhase::kDeleted) phase_ = SessionPhase::kFinalized;
  }
  void Delete() {
    if (phase_ == SessionPhase::kDeleted) return;
    before_deletion_ = phase_;
    phase_ = SessionPhase::kDeleted;
  }
  void Undelete() {
    if (phase_ == SessionPhase::kDeleted) phase_ = before_deletion_;
  }

 private:
  SessionPhase phase_ = SessionPhase::kActive;
  SessionPhase before_deletion_ = SessionPhase::kActive;
};

// Who writes a session. A store without leases (memory, SQLite) leaves epoch 0 and the writer role.
class SessionLease {
 public:
  enum class Role { kWriter, kLeaseLost, kFollower };

  Role role() const { return role_; }
  uint64_t epoch() const { return epoch_; }  // 0: no lease (a store of one server)
  bool writes() const { return role_ == Role::kWriter; }

  // This server writes under lease `epoch`.
  void Hold(uint64_t epoch) {
    epoch_ = epoch;
    role_ = Role::kWriter;
  }
  // A write was refused: another server took the lease. A follower stays one.
  void Lose() {
    if (role_ == Role::kWriter) role_ = Role::kLeaseLost;
  }
  // From now on the store is read, never written.
  void Follow() {
    epoch_ = 0;
    role_ = Role::kFollower;
  }

 private:
  uint64_t epoch_ = 0;
  Role role_ = Role::kWriter;
};

}  // namespace starref

#endif  // STARREF_SERVER_SESSION_STATE_H_
