// flight_session.h — one flight's live state in the server: its configuration, every sample it
// was given (so that the final assessment is exactly the offline one, time-offset re-pairing
// included), a live pass of the core pipeline for running estimates, and the summary once
// finalised. Thread-safe: every method takes the session's lock.
#ifndef STARREF_SERVER_FLIGHT_SESSION_H_
#define STARREF_SERVER_FLIGHT_SESSION_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/flight_assessment.h"
#include "proto/translation.h"
#include "starref/v1/starref.pb.h"

namespace starref {

struct BatchOutcome {
  uint64_t highest_sequence = 0;
  bool duplicate = false;                        // already held: acknowledged, not applied again
  std::optional<v1::RunningEstimate> estimate;   // when the cadence says so
  std::optional<v1::ReferenceColumns> references;
};

class FlightSession {
 public:
  // Validates the configuration; errors name the field.
  // `max_samples` bounds what the session holds (IHDST and INS together; 48–64 bytes each).
  static absl::StatusOr<std::unique_ptr<FlightSession>> Create(std::string id, const v1::SessionConfig& config,
                                                               const EopTable* server_table,
                                                               size_t max_samples = kDefaultMaxSamples);
  static constexpr size_t kDefaultMaxSamples = 20'000'000;  // a 10 h flight at 400 Hz + 25 Hz

  const std::string& id() const { return id_; }
  v1::Session Describe() const;

  // Applies a batch as a whole or not at all: every sample is checked (fields, order against
  // what the session holds, Earth orientation) before anything changes. A batch whose sequence
  // is not above the highest held is acknowledged and ignored. FailedPrecondition once finalised.
  absl::StatusOr<BatchOutcome> AddBatch(const v1::SampleBatch& batch, bool want_references);

  uint64_t highest_sequence() const;
  // The latest running estimate; FailedPrecondition before any epoch was paired.
  absl::StatusOr<v1::RunningEstimate> Latest() const;

  // Called with every new running estimate (from the thread that added the batch). Returns a
  // handle for RemoveWatcher.
  using Watcher = std::function<void(const v1::RunningEstimate&)>;
  int AddWatcher(Watcher watcher);
  void RemoveWatcher(int handle);

  // Ends ingest and assesses the flight over every sample held (idempotent).
  absl::StatusOr<v1::AssessmentSummary> Finalize();
  // FailedPrecondition until finalised.
  absl::StatusOr<v1::AssessmentSummary> Summary() const;
  absl::StatusOr<std::vector<EpochError>> AttitudeErrors() const;
  TimeScale time_scale() const { return time_scale_; }

 private:
  FlightSession() = default;
  void StartLivePass();

  mutable std::mutex mu_;
  std::string id_;
  v1::SessionConfig config_;
  AssessmentOptions options_;
  TimeScale time_scale_ = TimeScale::kGps;
  SessionEarthOrientation eop_;
  std::optional<EarthOrientationProvider> provider_;
  uint32_t estimate_every_ = 1;
  size_t max_samples_ = kDefaultMaxSamples;
  std::vector<IhdstSample> ihdst_;
  std::vector<InsSample> ins_;
  uint64_t highest_sequence_ = 0;
  uint64_t batches_ = 0;
  Warnings warnings_;
  std::unique_ptr<FlightAssessment> live_;
  std::optional<v1::RunningEstimate> latest_;
  RunningAttitudeErrorStatistics running_after_;  // AME of each epoch at the estimate when it arrived
  size_t errors_seen_ = 0;
  std::vector<std::pair<int, Watcher>> watchers_;
  int next_watcher_ = 1;
  bool finalized_ = false;
  std::optional<v1::AssessmentSummary> summary_;
  std::vector<EpochError> errors_;
};

}  // namespace starref

#endif  // STARREF_SERVER_FLIGHT_SESSION_H_
