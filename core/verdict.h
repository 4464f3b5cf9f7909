// verdict.h — whether the data fit the model and the settings they were read with.
//
// Observability answers "can X and Y be told apart by this motion?"; the verdict answers "can these
// numbers be trusted?". A flight is VERDICT_OK only when every check passes:
//   epochs       at least min_epochs paired: fewer leave the fit untestable and σ unproven;
//   fit          χ²/dof of the residuals under the declared noise model ≤ max_chi2_per_dof;
//   outliers     at most max_outlier_fraction of the paired epochs past the outlier gate;
//   misalignment |Y| ≤ max_misalignment_deg: a working INS is aligned to a fraction of a degree,
//                and a large Y is the signature of a wrong time scale, Earth orientation, frame
//                model or position (X has no such bound: a tracker may be mounted at any angle);
//   Earth orientation  given, and the flight within max_eop_days_outside of the table;
//   time offset  (when estimated) inside the search range, σ ≤ max_time_offset_sigma_s;
// and observability OK (otherwise the verdict is NOT_OBSERVABLE). Each failed check is a reason
// that names the check, the measured value, the threshold and what to do. What does not make a
// result suspect but changes how to read it (σ conservative) is a note.
#ifndef STARREF_CORE_VERDICT_H_
#define STARREF_CORE_VERDICT_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/clock_offset_search.h"
#include "core/eop.h"
#include "core/estimation.h"
#include "core/time.h"

namespace starref {

enum class Verdict { kOk, kSuspect, kNotObservable };
absl::string_view VerdictName(Verdict v);  // "VERDICT_OK", ...

// The thresholds, each with the command-line option that sets it.
struct VerdictThresholds {
  double max_chi2_per_dof = 4;            // --max-chi2-per-dof
  double max_outlier_fraction = 0.05;     // --max-outlier-fraction
  double max_misalignment_deg = 2;        // --max-misalignment-deg
  double max_eop_days_outside = 30;       // --max-eop-days-outside
  double max_time_offset_sigma_s = 1e-3;  // --max-time-offset-sigma-s
  int64_t min_epochs = 100;               // --min-epochs
};
absl::Status ValidateVerdictThresholds(const VerdictThresholds& t);

// Below it χ²/dof says the declared noise is larger than the data's: noted, not suspect.
inline constexpr double kConservativeChi2PerDof = 0.25;
// A clock offset the rate search finds is named in the reasons from this size on.
inline constexpr double kClockOffsetWorthNamingS = 5e-3;
// The rate search's result is used only with at least this correlation.
inline constexpr double kClockSearchMinCorrelation = 0.5;

// What the checks look at.
struct VerdictInputs {
  const Estimate* estimate = nullptr;
  int64_t paired = 0;
  bool estimate_time_offset = false;
  double time_offset_search_s = 0;          // ±range of the coarse search (0: none)
  std::optional<double> outlier_sigma = 5;  // nullopt: no rejection
  std::optional<ClockOffsetFound> clock_search;
  std::optional<TaiTime> first_epoch, last_epoch;
  TimeScale time_scale = TimeScale::kGps;  // the scale the input times were read in (for hints)
  const EarthOrientationProvider* eop = nullptr;
  // The diagnosis found the reading that explains the data (diagnosis.h): the misfit's reasons
  // point at it instead of listing the usual causes.
  bool cause_diagnosed = false;
};

struct VerdictReport {
  Verdict verdict = Verdict::kOk;
  std::vector<std::string> reasons;
  std::vector<std::string> notes;
  // σ scaled by √(χ²/dof), when the fit check failed.
  std::optional<double> sigma_scale;
};

VerdictReport JudgeAssessment(const VerdictInputs& in, const VerdictThresholds& thresholds);

// A fitted INS error that no INS shows (at a bound of ins_error_model.h, or far above the declared
// white level): a misread input soaked up as "INS error".
bool InsErrorImplausible(const InsErrorFit& fit);

// The fit, the outlier or the INS error check fails: the data do not fit the model as read.
bool FitsBadly(const Estimate& e, int64_t paired, const VerdictThresholds& thresholds);

// A usable result of the clock search (correlation high enough), if any.
std::optional<ClockOffsetFound> UsableClockSearch(const std::optional<ClockOffsetFound>& found);

}  // namespace starref

#endif  // STARREF_CORE_VERDICT_H_
