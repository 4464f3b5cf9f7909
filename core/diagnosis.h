// diagnosis.h — what went wrong with a flight's data, proven by refitting (design §7.2).
//
// When the fit, the outliers, the INS error model or |Y| fail, the usual mistakes are tried on a
// subsample spread over the flight, each by reading the same samples again as if that mistake had
// been made, and refitting (the white-noise MLE with its gate): the other quaternion frame and
// order of either stream, the INS's ENU heading, radians or ENU frame, one stream's times in another
// time scale (whole leap-second offsets at the flight's date, TT's 32.184 s), stellar aberration
// corrected when it should not have been or not when it should, latitude and longitude swapped.
// The trials are ranked by their χ²/dof. The best one that fits far better than the data as read
// is then run over the whole flight (flight_assessment.h's AssessFlight) to prove it: only a trial that
// passes the fit and |Y| checks there "explains" the data, and only then is its fix suggested.
//
// The subsample: the first valid tracker sample every 0.5 s (every 1 s, 2 s, … once 3,000 are
// kept, dropping every other one), with the two INS samples around it at each time shift tried,
// from a ring of the last two minutes of INS samples. About 3 MB whatever the flight's length.
//
// Frozen streams: a logger that repeats its last row while the times go on (a frozen INS, a
// tracker holding its last attitude) leaves runs of identical values no moving vehicle gives.
// Runs of at least 2 s and 10 samples are found as the samples arrive; their epochs are left out
// of the estimate and listed as rejected segments with their cause.
#ifndef STARREF_CORE_DIAGNOSIS_H_
#define STARREF_CORE_DIAGNOSIS_H_

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"
#include "core/aberration.h"
#include "core/align.h"
#include "core/eop.h"
#include "core/frames.h"
#include "core/input_conventions.h"
#include "core/noise_model.h"
#include "core/time.h"

namespace starref {

enum class DiagnosisCause {
  kTrackerQuaternionFrame,  // q_si written for q_is (or the other way)
  kTrackerQuaternionOrder,  // scalar last for first
  kTrackerJplQuaternion,    // both: a JPL quaternion
  kInsQuaternionFrame,
  kInsQuaternionOrder,
  kInsHeading,              // an ENU yaw for a heading
  kInsAngleUnit,            // radians for degrees
  kInsFrame,                // a whole ENU attitude
  kTimeScale,               // one file's times in another scale
  kAberration,              // corrected once too often, or not at all
  kLatLonSwapped,
  kClockOffset,
  kInsNoise,                // the declared INS noise too small
  kFrozenIns,
  kFrozenTracker,
  kUnexplained,             // nothing tried explains the misfit
  kOutlierRun,              // a run of tracker epochs past the gate (a segment, not a diagnosis)
  kClockDrift,              // the INS clock runs fast or slow
};
absl::string_view DiagnosisCauseName(DiagnosisCause cause);  // "TRACKER_QUATERNION_FRAME", ...

// One reading of the data tried, relative to how it was read.
struct InputHypothesis {
  InputConventions conventions;  // the conventions to read the files in instead
  double ins_shift_s = 0;        // the INS sample for tracker time t is the one stamped t − τ0 + this
  bool toggle_aberration = false;
  bool swap_lat_lon = false;
};

// The aberration correction a trial toggles to: annual and diurnal when none was applied, none
// when any was.
AberrationTerms ToggledAberration(AberrationTerms terms);

struct Diagnosis {
  DiagnosisCause cause = DiagnosisCause::kUnexplained;
  std::string description;   // what was wrong, and what the change gives
  double chi2_per_dof = 0;   // the fit with the change: over the whole flight once proven, else the subsample's
  bool whole_flight = false; // chi2_per_dof is the whole flight's
  std::string fix;           // the exact options to rerun with; empty unless it explains the data
  bool explains = false;     // the whole flight passes the fit and |Y| checks with the change
  InputHypothesis hypothesis;
};

// A span of one stream whose samples were left out, and why (UTC in the summary).
struct RejectedSegment {
  TaiTime start, end;
  int64_t samples = 0;  // of the stream
  int64_t epochs = 0;   // tracker epochs inside it
  DiagnosisCause cause = DiagnosisCause::kFrozenIns;
};

// The sample-level transform of a hypothesis, given how the samples were read.
IhdstSample ReadAgain(const InputHypothesis& h, const InputConventions& read, const IhdstSample& s);
InsSample ReadAgain(const InputHypothesis& h, const InputConventions& read, bool euler, const InsSample& s);

// Finds runs of identical samples (see the file comment) in one stream, in time order.
class FrozenRunFinder {
 public:
  static constexpr int64_t kMinRunNs = 2'000'000'000;
  static constexpr int64_t kMinRunSamples = 10;
  // `values` of one sample: the numbers that a frozen logger repeats exactly.
  void Add(TaiTime t, const std::array<double, 7>& values);
  void Finish();
  const std::vector<RejectedSegment>& runs() const { return runs_; }

 private:
  std::array<double, 7> last_{};
  std::optional<TaiTime> run_start_, last_t_;
  int64_t run_samples_ = 0;
  std::vector<RejectedSegment> runs_;
};

// The subsample the trials refit (see the file comment).
class DiagnosisSampleKeeper {
 public:
  static constexpr size_t kMaxKept = 3000;
  // `ihdst_scale`, `ins_scale`: how the times were read (for the shifts to try), `pairing_offset_s`
  // the τ0 of the pass, `max_gap_s` the pairing's.
  DiagnosisSampleKeeper(TimeScale ihdst_scale, TimeScale ins_scale, double pairing_offset_s, double max_gap_s);

  void AddIhdst(const IhdstSample& s);
  void AddIns(const InsSample& s);
  void Finish();

  struct Shift {
    double s = 0;
    TimeScale read_as = TimeScale::kGps, written_in = TimeScale::kGps;
    bool ins_file = true;  // the INS file's times are wrong (else the tracker's)
  };
  struct Epoch {
    IhdstSample tracker;
    std::vector<std::optional<std::pair<InsSample, InsSample>>> ins_at_shift;  // per shifts()
  };
  const std::vector<Shift>& shifts() const { return shifts_; }
  const std::vector<Epoch>& epochs() const { return kept_; }
  double pairing_offset_s() const { return pairing_offset_s_; }
  double max_gap_s() const { return max_gap_s_; }

 private:
  void Resolve(const IhdstSample& s);
  TimeScale ihdst_scale_, ins_scale_;
  double pairing_offset_s_, max_gap_s_;
  std::vector<Shift> shifts_;
  int64_t reach_ns_ = 0;  // the largest |shift| and the gap
  int64_t spacing_ns_ = 500'000'000;
  std::optional<int64_t> next_keep_ns_;
  std::deque<InsSample> ring_;
  std::deque<IhdstSample> pending_;
  std::vector<Epoch> kept_;
};

// A trial's result on the subsample.
struct Trial {
  InputHypothesis hypothesis;
  DiagnosisCause cause = DiagnosisCause::kUnexplained;
  std::string description;  // "read as q_si (the inverse)"
  std::string fix;          // the options that make the change
  double chi2_per_dof = 0;  // on the subsample, with the gate
  double outlier_fraction = 0;
  double misalignment_deg = 0;  // |Y|
  int64_t epochs = 0;
};

struct TrialSettings {
  FrameModel frame_model = FrameModel::kIau2006;
  AberrationTerms aberration;
  InputConventions conventions;
  std::optional<bool> ins_euler;
  NoiseModel noise = NoiseModel::Default();
  const EarthOrientationProvider* eop = nullptr;
};

// The data as read (the first entry, an empty hypothesis) and every usual mistake that applies,
// refitted on the subsample, the mistakes ranked by χ²/dof.
std::vector<Trial> RunTrials(const DiagnosisSampleKeeper& kept, const TrialSettings& settings);

}  // namespace starref

#endif  // STARREF_CORE_DIAGNOSIS_H_
