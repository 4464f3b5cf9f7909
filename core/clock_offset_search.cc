#include "core/clock_offset_search.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace starref {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int64_t FloorDiv(int64_t a, int64_t b) { return a / b - (a % b != 0 && (a < 0) != (b < 0)); }

// Pearson correlation of a[i + lag] and b[i] over the indices where both are known.
double Correlation(const std::vector<double>& a, const std::vector<double>& b, int64_t lag, int64_t* overlap) {
  double n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  const int64_t size = static_cast<int64_t>(b.size());
  for (int64_t i = std::max<int64_t>(0, -lag); i < size && i + lag < static_cast<int64_t>(a.size()); ++i) {
    const double x = a[i + lag], y = b[i];
    if (std::isnan(x) || std::isnan(y)) continue;
    n += 1;
    sa += x;
    sb += y;
    saa += x * x;
    sbb += y * y;
    sab += x * y;
  }
  *overlap = static_cast<int64_t>(n);
  if (n < 2) return kNaN;
  const double va = saa - sa * sa / n, vb = sbb - sb * sb / n;
  if (!(va > 0) || !(vb > 0)) return kNaN;
  return (sab - sa * sb / n) / std::sqrt(va * vb);
}

}  // namespace

RateMagnitudeTrack::RateMagnitudeTrack(double bin_s, double half_baseline_s)
    : bin_ns_(std::max<int64_t>(1, std::llround(bin_s * 1e9))),
      half_baseline_bins_(std::max<int64_t>(1, std::llround(half_baseline_s / bin_s))) {}

int64_t RateMagnitudeTrack::Bin(const Kept& k) const { return FloorDiv(k.t_ns, bin_ns_); }

void RateMagnitudeTrack::Keep(std::vector<Kept>& kept, TaiTime t, const Eigen::Quaterniond& q) const {
  if (!kept.empty() && Bin(kept.back()) >= FloorDiv(t.ns, bin_ns_)) return;
  kept.push_back({q.cast<float>(), t.ns});
}

void RateMagnitudeTrack::AddIhdst(TaiTime t, const Eigen::Quaterniond& q_is) { Keep(ihdst_, t, q_is); }

void RateMagnitudeTrack::AddIns(TaiTime t, const Eigen::Quaterniond& q_ng) { Keep(ins_, t, q_ng); }

std::vector<std::pair<int64_t, double>> RateMagnitudeTrack::Rates(const std::vector<Kept>& kept) const {
  // |ω| at each kept sample's own instant: the rotation between the earliest kept sample within
  // half a baseline before it and the latest within half a baseline after it (a stream slower
  // than the bins keeps every other bin or fewer), over their time apart; none across a gap.
  std::vector<std::pair<int64_t, double>> at;  // (t_ns, |ω|)
  at.reserve(kept.size());
  size_t lo = 0, hi = 0;
  for (size_t k = 0; k < kept.size(); ++k) {
    const int64_t want_lo = Bin(kept[k]) - half_baseline_bins_, want_hi = Bin(kept[k]) + half_baseline_bins_;
    while (lo < k && Bin(kept[lo]) < want_lo) ++lo;
    if (hi < k) hi = k;
    while (hi + 1 < kept.size() && Bin(kept[hi + 1]) <= want_hi) ++hi;
    if (lo == k || hi == k || Bin(kept[hi]) - Bin(kept[lo]) < half_baseline_bins_ * 3 / 2) continue;
    const double dt = static_cast<double>(kept[hi].t_ns - kept[lo].t_ns) * 1e-9;
    if (!(dt > 0)) continue;
    const Eigen::Quaternionf d = kept[lo].q.conjugate() * kept[hi].q;
    const double angle = 2 * std::atan2(static_cast<double>(d.vec().norm()), std::abs(static_cast<double>(d.w())));
    at.emplace_back((kept[lo].t_ns + kept[hi].t_ns) / 2, angle / dt);
  }
  return at;
}

std::vector<double> RateMagnitudeTrack::OnGrid(const std::vector<std::pair<int64_t, double>>& at, int64_t first_bin,
                                               size_t bins) const {
  // At bin b, the value at its centre, linearly between neighbouring estimates at most a
  // baseline apart: a stream's samples sit anywhere in their bins (a tracker 3.1 ms off the INS
  // grid), and the offset found must not take that in.
  std::vector<double> grid(bins, kNaN);
  const int64_t max_apart = 2 * half_baseline_bins_ * bin_ns_;
  size_t i = 0;
  for (size_t b = 0; b < bins; ++b) {
    const int64_t t = (first_bin + static_cast<int64_t>(b)) * bin_ns_ + bin_ns_ / 2;
    while (i + 1 < at.size() && at[i + 1].first < t) ++i;
    if (i + 1 >= at.size()) break;
    const auto [t0, r0] = at[i];
    const auto [t1, r1] = at[i + 1];
    if (t < t0 || t > t1 || t1 - t0 > max_apart) continue;
    grid[b] = r0 + static_cast<double>(t - t0) / static_cast<double>(t1 - t0) * (r1 - r0);
  }
  return grid;
}

std::optional<ClockOffsetFound> RateMagnitudeTrack::Search(double range_s) const {
  if (ihdst_.empty() || ins_.empty()) return std::nullopt;
  const int64_t first = std::min(Bin(ihdst_.front()), Bin(ins_.front()));
  const int64_t last = std::max(Bin(ihdst_.back()), Bin(ins_.back()));
  const size_t bins = static_cast<size_t>(last - first + 1);
  if (bins > (size_t{1} << 28)) return std::nullopt;  // streams days apart: nothing to correlate
  const std::vector<double> tracker = OnGrid(Rates(ihdst_), first, bins), ins = OnGrid(Rates(ins_), first, bins);
  // τ > 0: the INS sample stamped t is the instant t + τ, so INS bin b goes with tracker bin b + lag.
  const int64_t max_lag = std::max<int64_t>(1, std::llround(range_s * 1e9 / static_cast<double>(bin_ns_)));
  std::vector<double> corr(2 * max_lag + 1, kNaN);
  std::vector<int64_t> overlap(corr.size(), 0);
  int64_t best = -1;
  for (int64_t lag = -max_lag; lag <= max_lag; ++lag) {
    const size_t i = static_cast<size_t>(lag + max_lag);
    corr[i] = Correlation(tracker, ins, lag, &overlap[i]);
    if (overlap[i] < 100 || std::isnan(corr[i])) continue;
    if (best < 0 || corr[i] > corr[best]) best = static_cast<int64_t>(i);
  }
  // The best at an end of the range: the peak lies outside it, if anywhere.
  if (best <= 0 || best + 1 >= static_cast<int64_t>(corr.size())) return std::nullopt;
  double delta = 0;  // the parabola's vertex, in bins from the best
  if (best > 0 && best + 1 < static_cast<int64_t>(corr.size()) && !std::isnan(corr[best - 1]) &&
      !std::isnan(corr[best + 1])) {
    const double a = corr[best - 1], b = corr[best], c = corr[best + 1];
    const double curvature = a - 2 * b + c;
    if (curvature < 0) delta = std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
  }
  ClockOffsetFound found;
  found.tau_s = (static_cast<double>(best - max_lag) + delta) * static_cast<double>(bin_ns_) * 1e-9;
  found.correlation = corr[best];
  found.overlap = overlap[best];
  return found;
}

}  // namespace starref
