// clock_offset_search.h — a coarse INS clock offset τ from far away, before the Gauss–Newton
// refinement (whose linearisation dB/dτ = ω only holds for offsets of milliseconds).
//
// The magnitude of a body's angular rate does not depend on the frame the body's axes are given
// in, nor (to 0.004°/s, the Earth's rate) on whether its attitude is taken against inertial space
// (the tracker, q_is) or the local level (the INS, q_n'g). So |ω| of the tracker and |ω| of the INS
// are one signal seen by two clocks, whatever the installation X and misalignment Y, and the
// shift that best correlates them is the clock offset (as Kalibr seeds its time shift).
//
// Both streams are kept at one sample per `bin_s` (the first in each bin: 24 bytes a bin and
// stream, 8.6 MB for both in an hour at 0.02 s); |ω| at a kept sample is the rotation between the
// kept samples `half_baseline_s` before and after it over their time apart, which holds the INS's
// per-sample noise (0.01° at 100 Hz) to 0.07°/s against the degrees per second of manoeuvres.
// Search() tries every shift of the bins in ±range and refines the best by a parabola through it
// and its neighbours: to about 15 ms on a 2-minute flight, well inside what the Gauss–Newton
// refinement of τ starts from (the assessment refines a found offset that way, see
// flight_assessment.h).
#ifndef STARREF_CORE_CLOCK_OFFSET_SEARCH_H_
#define STARREF_CORE_CLOCK_OFFSET_SEARCH_H_

#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "core/instant.h"

namespace starref {

struct ClockOffsetFound {
  double tau_s = 0;        // the INS sample stamped t is the instant t + τ of the tracker's clock
  double correlation = 0;  // Pearson correlation of the two |ω| series at τ
  int64_t overlap = 0;     // bins compared at τ
  // Set by an assessment that did not estimate τ but fit badly: what estimating it from here finds
  // (the MLE's τ and its fit), to name the offset precisely.
  std::optional<double> refined_tau_s, refined_chi2_per_dof;
  bool refined_passes = false;  // and that estimate passes every check of the fit (flight_assessment.cc)
};

class RateMagnitudeTrack {
 public:
  explicit RateMagnitudeTrack(double bin_s = 0.02, double half_baseline_s = 0.1);

  // In time order per stream.
  void AddIhdst(TaiTime t, const Eigen::Quaterniond& q_is);
  void AddIns(TaiTime t, const Eigen::Quaterniond& q_ng);

  // The best offset in [−range_s, range_s]; nullopt when the flight has too little rate change to
  // tell (fewer than 100 overlapping bins, or |ω| of either stream nearly constant), or when the
  // best lies at an end of the range (the peak is outside it).
  std::optional<ClockOffsetFound> Search(double range_s) const;

  size_t bins_kept() const { return ihdst_.size() + ins_.size(); }

 private:
  struct Kept {
    Eigen::Quaternionf q;  // float: 1e-7 of a radian is far below what the search resolves
    int64_t t_ns;
  };
  // |ω| at the kept samples' instants, and on the bin centres from first_bin on (NaN where none).
  std::vector<std::pair<int64_t, double>> Rates(const std::vector<Kept>& kept) const;
  std::vector<double> OnGrid(const std::vector<std::pair<int64_t, double>>& at, int64_t first_bin, size_t bins) const;
  void Keep(std::vector<Kept>& kept, TaiTime t, const Eigen::Quaterniond& q) const;
  int64_t Bin(const Kept& k) const;

  int64_t bin_ns_;
  int64_t half_baseline_bins_;
  std::vector<Kept> ihdst_, ins_;
};

}  // namespace starref

#endif  // STARREF_CORE_CLOCK_OFFSET_SEARCH_H_
