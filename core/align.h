// align.h — pairing IHDST epochs with the INS attitude at the same instant (design §5).
//
// The INS usually runs faster than the tracker (100–400 Hz against 25 Hz). Each IHDST epoch t is
// paired with the INS attitude at t by slerp between the two bracketing INS samples (any input
// sign), and the position by linear interpolation. With a time offset τ, the INS sample stamped u
// describes the instant u + τ of the IHDST's clock, so epoch t reads the INS at u = t − τ. An
// epoch whose bracketing INS samples are not both within `max_gap_s` of it is not paired, and is
// counted. Streams are pushed in any interleaving; each must be strictly increasing in time.
#ifndef STARREF_CORE_ALIGN_H_
#define STARREF_CORE_ALIGN_H_

#include <cstdint>
#include <deque>
#include <span>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "core/frames.h"
#include "core/time.h"

namespace starref {

struct IhdstSample {
  TaiTime t;
  Eigen::Quaterniond q_is;  // attitude of s relative to i
  bool valid = true;        // the tracker's own validity flag; invalid epochs are skipped
};

struct InsSample {
  TaiTime t;
  Eigen::Quaterniond q_ng;  // attitude of g relative to n' (the INS's navigation frame)
  GeodeticPosition position;
};

struct PairedEpoch {
  TaiTime t;  // the IHDST epoch
  Eigen::Quaterniond q_is;
  Eigen::Quaterniond q_ng;  // INS attitude interpolated to t
  GeodeticPosition position;
  Eigen::Vector3d rate_g;   // INS body angular rate at t, g frame, rad/s (for the time offset)
  double ins_fraction = 0;  // where between its two INS samples q_ng was interpolated (0: at one)
};

struct AlignmentOptions {
  double time_offset_s = 0;  // τ of design §5
  // A clock drift κ (s/s): τ(t) = time_offset_s + κ·(t − drift_reference), for the epoch at t.
  double clock_drift = 0;
  int64_t drift_reference_ns = 0;  // TaiTime
  double max_gap_s = 0.05;
  // The INS body rate at an epoch (the regressor of the time offset) is the mean rate over
  // ±rate_window_s, not the difference of two neighbouring samples: with 0.01° of INS noise at
  // 100 Hz a neighbour difference carries 0.024 rad/s of noise, which would bias the estimated
  // offset towards zero (errors in variables). Over ±0.1 s the noise is 0.0012 rad/s.
  double rate_window_s = 0.1;
};

class EpochAligner {
 public:
  explicit EpochAligner(AlignmentOptions options);

  // InvalidArgument if a sample is not strictly after the previous one of its stream; the
  // aligner is then unchanged.
  absl::Status AddIns(const InsSample& sample);
  absl::Status AddIhdst(const IhdstSample& sample);
  // The same for several samples of one stream in time order, paired once after the last: the
  // same pairs as one at a time. At the first sample out of order, none of them is added.
  absl::Status AddIns(std::span<const InsSample> samples);
  absl::Status AddIhdst(std::span<const IhdstSample> samples);

  // No more samples will come: every pending epoch is decided.
  void Finish();

  // The epochs paired since the last call, in time order.
  std::vector<PairedEpoch> TakePaired();

  int64_t unpaired() const { return unpaired_; }
  int64_t invalid() const { return invalid_; }
  int64_t ins_count() const { return ins_count_; }
  int64_t ihdst_count() const { return ihdst_count_; }

 private:
  void Process();
  void Prune();

  AlignmentOptions options_;
  int64_t offset_ns_;
  int64_t OffsetAt(int64_t t_ns) const;  // τ(t) in ns
  int64_t gap_ns_;
  int64_t rate_window_ns_;
  std::vector<InsSample> ins_;  // buffered from ins_head_ on; those before are let go of
  size_t ins_head_ = 0;
  std::deque<IhdstSample> pending_;
  std::vector<PairedEpoch> ready_;
  bool finished_ = false;
  bool have_ins_ = false, have_ihdst_ = false;
  TaiTime last_ins_, last_ihdst_;
  int64_t unpaired_ = 0, invalid_ = 0, ins_count_ = 0, ihdst_count_ = 0;
};

// Linear interpolation of two positions at fraction f, taking the short way across ±180°.
GeodeticPosition InterpolatePosition(const GeodeticPosition& a, const GeodeticPosition& b, double f);

}  // namespace starref

#endif  // STARREF_CORE_ALIGN_H_
