// Tests of server/session_state.h: every transition of a session's phase and of its lease, from
// every state, against the table in that header.
#include "server/session_state.h"

#include <vector>

#include "gtest/gtest.h"

namespace starref {
namespace {

using Phase = SessionPhase;
using Role = SessionLease::Role;

// A lifecycle brought to `phase` by the transitions a session goes through.
SessionLifecycle At(Phase phase) {
  SessionLifecycle l;
  switch (phase) {
    case Phase::kActive: break;
    case Phase::kFinalizing: l.BeginFinalizing(); break;
    case Phase::kFinalized:
      l.BeginFinalizing();
      l.Finalized();
      break;
    case Phase::kDeleted: l.Delete(); break;
  }
  return l;
}

TEST(SessionLifecycle, StartsActiveAndTakesBatchesOnlyThen) {
  EXPECT_EQ(SessionLifecycle().phase(), Phase::kActive);
  for (Phase p : {Phase::kActive, Phase::kFinalizing, Phase::kFinalized, Phase::kDeleted}) {
    const SessionLifecycle l = At(p);
    ASSERT_EQ(l.phase(), p);
    EXPECT_EQ(l.takes_batches(), p == Phase::kActive);
    EXPECT_EQ(l.finalized(), p == Phase::kFinalized);
    EXPECT_EQ(l.deleted(), p == Phase::kDeleted);
  }
}

TEST(SessionLifecycle, BeginFinalizingMovesOnlyAnActiveSessionAndRepeats) {
  const std::vector<std::pair<Phase, Phase>> expected = {{Phase::kActive, Phase::kFinalizing},
                                                         {Phase::kFinalizing, Phase::kFinalizing},
                                                         {Phase::kFinalized, Phase::kFinalized},
                                                         {Phase::kDeleted, Phase::kDeleted}};
  for (const auto& [from, to] : expected) {
    SessionLifecycle l = At(from);
    EXPECT_EQ(l.BeginFinalizing(), to == Phase::kFinalizing);
    EXPECT_EQ(l.phase(), to);
  }
}

TEST(SessionLifecycle, AFailedFinalisationReturnsToActiveAndNothingElseMoves) {
  for (Phase from : {Phase::kActive, Phase::kFinalizing, Phase::kFinalized, Phase::kDeleted}) {
    SessionLifecycle l = At(from);
    l.AbandonFinalizing();
    EXPECT_EQ(l.phase(), from == Phase::kFinalizing ? Phase::kActive : from);
  }
}

TEST(SessionLifecycle, FinalizedFromAnyPhaseButDeleted) {
  // A restored or observed session is found finalised without having been finalising here.
  for (Phase from : {Phase::kActive, Phase::kFinalizing, Phase::kFinalized, Phase::kDeleted}) {
    SessionLifecycle l = At(from);
    l.Finalized();
    EXPECT_EQ(l.phase(), from == Phase::kDeleted ? Phase::kDeleted : Phase::kFinalized);
  }
}

TEST(SessionLifecycle, AnUncommittedDeletionRestoresThePhaseItLeft) {
  for (Phase from : {Phase::kActive, Phase::kFinalizing, Phase::kFinalized}) {
    SessionLifecycle l = At(from);
    l.Delete();
    EXPECT_EQ(l.phase(), Phase::kDeleted);
    EXPECT_FALSE(l.BeginFinalizing());
    l.Delete();  // twice: still the phase before the first
    l.Undelete();
    EXPECT_EQ(l.phase(), from);
  }
  SessionLifecycle active;
  active.Undelete();  // not deleted: nothing to undo
  EXPECT_EQ(active.phase(), Phase::kActive);
}

TEST(SessionLease, AStoreOfOneServerWritesWithoutALease) {
  const SessionLease lease;
  EXPECT_EQ(lease.role(), Role::kWriter);
  EXPECT_EQ(lease.epoch(), 0u);
  EXPECT_TRUE(lease.writes());
}

TEST(SessionLease, AWriterLosesItsLeaseAndHoldsANewOne) {
  SessionLease lease;
  lease.Hold(7);
  EXPECT_EQ(lease.epoch(), 7u);
  lease.Lose();
  EXPECT_EQ(lease.role(), Role::kLeaseLost);
  EXPECT_FALSE(lease.writes());
  lease.Hold(9);
  EXPECT_EQ(lease.role(), Role::kWriter);
  EXPECT_EQ(lease.epoch(), 9u);
}

TEST(SessionLease, AFollowerWritesNothingAndALostWriteLeavesItAFollower) {
  SessionLease lease;
  lease.Hold(7);
  lease.Follow();
  EXPECT_EQ(lease.role(), Role::kFollower);
  EXPECT_EQ(lease.epoch(), 0u);
  EXPECT_FALSE(lease.writes());
  lease.Lose();
  EXPECT_EQ(lease.role(), Role::kFollower);
  lease.Hold(8);  // it took the lease: a writer again
  EXPECT_TRUE(lease.writes());
}

}  // namespace
}  // namespace starref
