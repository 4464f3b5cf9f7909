#include "core/align.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

// Beyond this many buffered INS samples (about 45 min at 400 Hz) the oldest are dropped, so a
// client that sends only INS cannot grow the buffer without bound.
constexpr size_t kMaxBufferedIns = 1 << 20;

// The mean body rate between two samples, expressed in the frame `q_at` (the rotation axis is
// the same in the frames of a, of b and of their midpoint).
Eigen::Vector3d MeanBodyRate(const InsSample& a, const InsSample& b, const Eigen::Quaterniond& q_at) {
  const double dt = b.t.SecondsSince(a.t);
  const Eigen::Vector3d rotation = LogSo3(a.q_ng.conjugate() * b.q_ng);
  const Eigen::Quaterniond mid = a.q_ng * ExpSo3(rotation / 2);
  return (q_at.conjugate() * mid) * (rotation / dt);
}

// InvalidArgument naming the first sample of a stream (numbered from `count`, the samples before
// it) that is not strictly after the one before it; `last` is the stream's last before these.
template <typename Sample>
absl::Status CheckAfterEachOther(std::span<const Sample> samples, bool have_last, TaiTime last, int64_t count,
                                 absl::string_view stream) {
  for (size_t i = 0; i < samples.size(); ++i) {
    if ((have_last || i > 0) && samples[i].t <= last) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s sample %d at %s is not after the previous one at %s; times must be strictly increasing",
                          stream, count + static_cast<int64_t>(i), FormatIsoUtc(samples[i].t), FormatIsoUtc(last)));
    }
    last = samples[i].t;
  }
  return absl::OkStatus();
}

}  // namespace

GeodeticPosition InterpolatePosition(const GeodeticPosition& a, const GeodeticPosition& b, double f) {
  const double dlon = WrapPi(b.lon_rad - a.lon_rad);
  return {a.lat_rad + f * (b.lat_rad - a.lat_rad), WrapPi(a.lon_rad + f * dlon), a.alt_m + f * (b.alt_m - a.alt_m)};
}

EpochAligner::EpochAligner(AlignmentOptions options)
    : options_(options),
      offset_ns_(std::llround(options.time_offset_s * 1e9)),
      gap_ns_(std::llround(options.max_gap_s * 1e9)),
      rate_window_ns_(std::llround(options.rate_window_s * 1e9)) {}

int64_t EpochAligner::OffsetAt(int64_t t_ns) const {
  if (options_.clock_drift == 0) return offset_ns_;
  return offset_ns_ + std::llround(options_.clock_drift * static_cast<double>(t_ns - options_.drift_reference_ns));
}

absl::Status EpochAligner::AddIns(const InsSample& sample) { return AddIns(std::span(&sample, 1)); }

absl::Status EpochAligner::AddIhdst(const IhdstSample& sample) { return AddIhdst(std::span(&sample, 1)); }

absl::Status EpochAligner::AddIns(std::span<const InsSample> samples) {
  RETURN_IF_ERROR(CheckAfterEachOther(samples, have_ins_, last_ins_, ins_count_, "INS"));
  if (samples.empty()) return absl::OkStatus();
  have_ins_ = true;
  last_ins_ = samples.back().t;
  ins_count_ += static_cast<int64_t>(samples.size());
  if (ins_.size() - ins_head_ + samples.size() <= kMaxBufferedIns) {
    ins_.insert(ins_.end(), samples.begin(), samples.end());
  } else {
    for (const InsSample& s : samples) {
      // At the cap, what is ready pairs before the oldest sample goes, as one at a time.
      if (ins_.size() - ins_head_ == kMaxBufferedIns) Process();
      ins_.push_back(s);
      if (ins_.size() - ins_head_ > kMaxBufferedIns) ++ins_head_;
    }
  }
  Process();
  return absl::OkStatus();
}

absl::Status EpochAligner::AddIhdst(std::span<const IhdstSample> samples) {
  RETURN_IF_ERROR(CheckAfterEachOther(samples, have_ihdst_, last_ihdst_, ihdst_count_, "IHDST"));
  if (samples.empty()) return absl::OkStatus();
  have_ihdst_ = true;
  last_ihdst_ = samples.back().t;
  ihdst_count_ += static_cast<int64_t>(samples.size());
  for (const IhdstSample& s : samples) {
    if (s.valid) {
      pending_.push_back(s);
    } else {
      ++invalid_;
    }
  }
  Process();
  return absl::OkStatus();
}

void EpochAligner::Finish() {
  finished_ = true;
  Process();
}

std::vector<PairedEpoch> EpochAligner::TakePaired() {
  std::vector<PairedEpoch> out;
  out.swap(ready_);
  return out;
}

void EpochAligner::Process() {
  const auto first = ins_.begin() + static_cast<std::ptrdiff_t>(ins_head_), last = ins_.end();
  while (!pending_.empty()) {
    const IhdstSample& e = pending_.front();
    const int64_t u = e.t.ns - OffsetAt(e.t.ns);  // the INS clock's reading for this epoch
    const auto after = std::lower_bound(first, last, u, [](const InsSample& s, int64_t v) { return s.t.ns < v; });
    if (after == last) {
      if (!finished_) break;  // a later INS sample may still bracket it
      ++unpaired_;
      pending_.pop_front();
      continue;
    }
    if (after == first && after->t.ns != u) {  // nothing before it will ever come
      ++unpaired_;
      pending_.pop_front();
      continue;
    }
    // Wait until the rate window is covered (or no more INS will come).
    if (!finished_ && ins_.back().t.ns < u + rate_window_ns_) break;
    const InsSample& b = *after;
    const InsSample& a = after->t.ns == u ? b : *(after - 1);
    if (u - a.t.ns > gap_ns_ || b.t.ns - u > gap_ns_) {
      ++unpaired_;
      pending_.pop_front();
      continue;
    }
    PairedEpoch p;
    p.t = e.t;
    p.q_is = e.q_is;
    if (&a == &b) {
      p.q_ng = b.q_ng;
      p.position = b.position;
    } else {
      const double f = static_cast<double>(u - a.t.ns) / static_cast<double>(b.t.ns - a.t.ns);
      p.q_ng = Slerp(a.q_ng, b.q_ng, f);
      p.ins_fraction = f;
      p.position = InterpolatePosition(a.position, b.position, f);
    }
    // The samples nearest to u ∓ rate window, within what is buffered.
    const auto lo =
        std::lower_bound(first, last, u - rate_window_ns_, [](const InsSample& s, int64_t v) { return s.t.ns < v; });
    auto hi =
        std::upper_bound(first, last, u + rate_window_ns_, [](int64_t v, const InsSample& s) { return v < s.t.ns; });
    if (hi != first) --hi;
    p.rate_g = hi > lo ? MeanBodyRate(*lo, *hi, p.q_ng) : Eigen::Vector3d::Zero();
    ready_.push_back(p);
    pending_.pop_front();
  }
  Prune();
}

void EpochAligner::Prune() {
  // Later epochs read the INS at u > (oldest pending, or last IHDST epoch) − τ: keep the last
  // sample at or before that and everything after.
  if (have_ihdst_) {
    const int64_t oldest = pending_.empty() ? last_ihdst_.ns : pending_.front().t.ns;
    const int64_t horizon = oldest - OffsetAt(oldest) - rate_window_ns_;
    while (ins_.size() - ins_head_ >= 2 && ins_[ins_head_ + 1].t.ns <= horizon) ++ins_head_;
  }
  // The samples let go of are erased in bulk, once they are as many as those kept (and at least
  // 64, at most 65,536: a buffer at its cap holds at most 1/16 more).
  if (ins_head_ >= 64 && ins_head_ >= std::min(ins_.size() - ins_head_, size_t{1} << 16)) {
    ins_.erase(ins_.begin(), ins_.begin() + static_cast<std::ptrdiff_t>(ins_head_));
    ins_head_ = 0;
  }
}

}  // namespace starref
