// flight_assessment.h — one flight from samples to assessment: pairing (align), the i → n
// conversion of each paired IHDST epoch (frames), the decoupling estimate (estimation) and the
// attitude errors before and after compensation (assessment). No I/O: samples are pushed in by a
// caller-supplied feed, which may be called more than once (see AssessFlight).
#ifndef STARREF_CORE_FLIGHT_ASSESSMENT_H_
#define STARREF_CORE_FLIGHT_ASSESSMENT_H_

#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/align.h"
#include "core/assessment.h"
#include "core/clock_offset_search.h"
#include "core/diagnosis.h"
#include "core/eop.h"
#include "core/estimation.h"
#include "core/frames.h"
#include "core/input_conventions.h"
#include "core/ins_characterization.h"
#include "core/verdict.h"
#include "core/warnings.h"

namespace starref {

struct AssessmentOptions {
  FrameModel frame_model = FrameModel::kIau2006;
  AberrationTerms aberration;  // annual and diurnal only: no vehicle velocity in the INS file
  // The pairing: alignment.time_offset_s is τ, applied, or the starting value when estimated.
  AlignmentOptions alignment;
  // The estimation. Each pass pairs with its own τ0 and sets estimator.pairing_time_offset_s to it.
  EstimatorOptions estimator;
  // The coarse clock-offset search over ±this (0: none): with estimate_time_offset its result
  // seeds the refinement; without, it names an offset the data show (see verdict.h).
  double time_offset_search_s = 1;
  VerdictThresholds thresholds;
  TimeScale time_scale = TimeScale::kGps;  // the input times' scale: for the verdict's hints
  std::optional<TimeScale> ins_time_scale;  // the INS file's, where it differs (nullopt: time_scale)
  // The INS's specification, if the flight is to be judged against one (empty: none).
  InsSpec ins_spec;
  // How the files' attitude columns were read (applied by the readers, recorded here), and whether
  // the INS gave Euler angles (nullopt: not known, as for a session's batches): the diagnosis tries
  // the other readings of the form given and names its fixes against these.
  InputConventions conventions;
  std::optional<bool> ins_euler;
};

// Checks every option; errors name the option and its value.
absl::Status ValidateAssessmentOptions(const AssessmentOptions& options);

struct AssessmentResult {
  Estimate estimate;
  int64_t paired = 0, unpaired = 0, outliers = 0;
  AttitudeErrorStatistics before, after;  // over the epochs that are not outliers
  // The INS's own error over the same epochs: its spread per navigation axis, its Allan deviation
  // (of the after-compensation error) and the specification's result.
  InsErrorCharacterization ins_error;
  FrameModel frame_model = FrameModel::kIau2006;
  Warnings warnings;
  VerdictReport verdict;
  TimeScale time_scale = TimeScale::kGps;          // of the input times
  std::optional<ClockOffsetFound> clock_search;    // the coarse search's result, if it ran and found one
  // What went wrong, best first (diagnosis.h): empty when the data fit as read.
  std::vector<Diagnosis> diagnoses;
  // Spans of a stream left out of the estimate, with their cause (a frozen logger).
  std::vector<RejectedSegment> rejected_segments;
  InputConventions conventions;  // as read
  AberrationTerms aberration;
  // With estimate_clock_drift: κ and its σ (s/s), τ (the estimate's time_offset_s) being at the
  // middle of the flight.
  std::optional<double> clock_drift, clock_drift_sigma;
  std::optional<TaiTime> first_epoch, last_epoch;  // paired
};

// What a pass changes about the data as read: a reading to prove (diagnosis.h; its INS time
// shift is in the pass's pairing offset), and spans of a stream to leave out.
struct PassChanges {
  std::optional<InputHypothesis> hypothesis;  // nullopt: as read
  std::vector<RejectedSegment> excluded;
};

// What the first pass keeps for the diagnosis.
struct DiagnosisSamples {
  std::optional<DiagnosisSampleKeeper> kept;
  std::vector<RejectedSegment> frozen;  // runs of identical samples, INS and tracker
};

// One pass over a flight with a fixed pairing time offset.
class FlightAssessment {
 public:
  // `track_rates`: keep what the clock-offset search and the diagnosis need (RateMagnitudeTrack,
  // DiagnosisSampleKeeper, the frozen-run finders).
  FlightAssessment(const AssessmentOptions& options, const EarthOrientationProvider& eop, double pairing_time_offset_s,
                   Warnings* warnings, bool track_rates = false, PassChanges changes = {});

  absl::Status AddIhdst(const IhdstSample& sample);
  absl::Status AddIns(const InsSample& sample);
  // Several samples of one stream in time order at once (see EpochAligner).
  absl::Status AddIhdst(std::span<const IhdstSample> samples);
  absl::Status AddIns(std::span<const InsSample> samples);
  // Decides every pending epoch; FailedPrecondition when no epoch could be paired.
  absl::Status Finish();

  DecouplingEstimator& estimator() { return estimator_; }
  const DecouplingEstimator& estimator() const { return estimator_; }
  const std::optional<RateMagnitudeTrack>& rate_track() const { return rate_track_; }
  // The verdict on an estimate of this pass's epochs (a running one, or Solve()'s).
  VerdictReport Judge(const Estimate& estimate, const std::optional<ClockOffsetFound>& clock_search,
                      bool cause_diagnosed = false) const;
  int64_t unpaired() const { return aligner_.unpaired() + aligner_.invalid(); }
  double pairing_time_offset_s() const { return pairing_time_offset_s_; }
  const AssessmentOptions& options() const { return options_; }
  // After Finish(): the first pass's subsample and frozen runs (moved out).
  DiagnosisSamples TakeDiagnosisSamples();
  // The spans left out, with the tracker epochs that fell in each.
  const std::vector<RejectedSegment>& excluded() const { return changes_.excluded; }

 private:
  absl::Status Drain();

  AssessmentOptions options_;
  EpochAligner aligner_;
  ReferenceConverter converter_;
  const EarthOrientationProvider& eop_;
  DecouplingEstimator estimator_;
  double pairing_time_offset_s_;
  NoiseModel noise_;
  Warnings* warnings_;
  std::optional<TaiTime> ihdst_first_, ihdst_last_, ins_first_, ins_last_;
  std::vector<EstimationEpoch> batch_;
  std::optional<RateMagnitudeTrack> rate_track_;
  PassChanges changes_;
  bool reread_ = false;  // changes_ alter the samples
  std::vector<IhdstSample> ihdst_changed_;
  std::vector<InsSample> ins_changed_;
  std::optional<DiagnosisSampleKeeper> keeper_;
  std::optional<FrozenRunFinder> frozen_ihdst_, frozen_ins_;
};

// A coarse clock offset this far from the one the first pass was paired with is paired again
// before the refinement.
inline constexpr double kRepairAfterSearchS = 2e-3;

// Pushes a whole flight into a pass.
using FlightFeed = std::function<absl::Status(FlightAssessment&)>;

// Assesses a flight. With the time offset estimated, the flight is paired again at the estimate
// whenever it moved by more than 20 µs from the offset used for pairing (at most 3 passes), so
// the interpolation happens at the right instants. `on_epoch`, if set, receives every epoch's
// errors in time order.
absl::StatusOr<AssessmentResult> AssessFlight(const AssessmentOptions& options, const EarthOrientationProvider& eop,
                                              const FlightFeed& feed,
                                              const std::function<void(const EpochError&)>& on_epoch = nullptr);

}  // namespace starref

#endif  // STARREF_CORE_FLIGHT_ASSESSMENT_H_
