#include "core/diagnosis.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/estimation.h"
#include "core/rotation.h"
#include "core/units.h"

namespace starref {

absl::string_view DiagnosisCauseName(DiagnosisCause cause) {
  switch (cause) {
    case DiagnosisCause::kTrackerQuaternionFrame: return "TRACKER_QUATERNION_FRAME";
    case DiagnosisCause::kTrackerQuaternionOrder: return "TRACKER_QUATERNION_ORDER";
    case DiagnosisCause::kTrackerJplQuaternion: return "TRACKER_JPL_QUATERNION";
    case DiagnosisCause::kInsQuaternionFrame: return "INS_QUATERNION_FRAME";
    case DiagnosisCause::kInsQuaternionOrder: return "INS_QUATERNION_ORDER";
    case DiagnosisCause::kInsHeading: return "INS_HEADING";
    case DiagnosisCause::kInsAngleUnit: return "INS_ANGLE_UNIT";
    case DiagnosisCause::kInsFrame: return "INS_FRAME";
    case DiagnosisCause::kTimeScale: return "TIME_SCALE";
    case DiagnosisCause::kAberration: return "ABERRATION";
    case DiagnosisCause::kLatLonSwapped: return "LAT_LON_SWAPPED";
    case DiagnosisCause::kClockOffset: return "CLOCK_OFFSET";
    case DiagnosisCause::kInsNoise: return "INS_NOISE";
    case DiagnosisCause::kFrozenIns: return "FROZEN_INS";
    case DiagnosisCause::kFrozenTracker: return "FROZEN_TRACKER";
    case DiagnosisCause::kUnexplained: return "UNEXPLAINED";
    case DiagnosisCause::kOutlierRun: return "OUTLIER_RUN";
    case DiagnosisCause::kClockDrift: return "CLOCK_DRIFT";
  }
  return "UNEXPLAINED";
}

AberrationTerms ToggledAberration(AberrationTerms terms) {
  const bool on = terms.annual || terms.diurnal;
  terms.annual = terms.diurnal = !on;
  return terms;
}

namespace {

std::array<double, 4> Wxyz(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }
Eigen::Quaterniond FromWxyz(const std::array<double, 4>& q) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
}

}  // namespace

// The hypothesis's conventions replace the reading's: the columns are recovered from the sample
// as read and read forward again.
IhdstSample ReadAgain(const InputHypothesis& h, const InputConventions& read, const IhdstSample& s) {
  IhdstSample out = s;
  if (h.conventions.ihdst_inverse != read.ihdst_inverse || h.conventions.ihdst_scalar_last != read.ihdst_scalar_last) {
    out.q_is = FromWxyz(TrackerQuaternionFromColumns(h.conventions, TrackerColumnsFromQuaternion(read, Wxyz(s.q_is))));
  }
  return out;
}

InsSample ReadAgain(const InputHypothesis& h, const InputConventions& read, bool euler, const InsSample& s) {
  InsSample out = s;
  const InputConventions& c = h.conventions;
  if (euler) {
    if (c.ins_heading_enu != read.ins_heading_enu || c.ins_radians != read.ins_radians ||
        c.ins_frame_enu != read.ins_frame_enu) {
      const EulerZyx e = EulerFromQuaternion(s.q_ng);
      const std::array<double, 3> columns =
          InsColumnsFromEuler(read, {e.roll * kRadToDeg, e.pitch * kRadToDeg, e.yaw * kRadToDeg});
      const std::array<double, 3> again = InsEulerFromColumns(c, columns);
      out.q_ng = QuaternionFromEuler({again[0] * kDegToRad, again[1] * kDegToRad, again[2] * kDegToRad});
    }
  } else if (c.ins_inverse != read.ins_inverse || c.ins_scalar_last != read.ins_scalar_last ||
             c.ins_frame_enu != read.ins_frame_enu) {
    out.q_ng = FromWxyz(InsQuaternionFromColumns(c, InsColumnsFromQuaternion(read, Wxyz(s.q_ng))));
  }
  if (h.swap_lat_lon) std::swap(out.position.lat_rad, out.position.lon_rad);
  return out;
}

void FrozenRunFinder::Add(TaiTime t, const std::array<double, 7>& values) {
  if (last_t_ && values == last_) {
    if (!run_start_) {
      run_start_ = *last_t_;
      run_samples_ = 1;
    }
    ++run_samples_;
  } else {
    Finish();
  }
  last_ = values;
  last_t_ = t;
}

void FrozenRunFinder::Finish() {
  if (run_start_ && last_t_ && last_t_->ns - run_start_->ns >= kMinRunNs && run_samples_ >= kMinRunSamples) {
    runs_.push_back({.start = *run_start_, .end = *last_t_, .samples = run_samples_});
  }
  run_start_.reset();
  run_samples_ = 0;
}

namespace {

// TAI − the scale at `at`, seconds: the offset a time written in it carries.
double TaiMinus(TimeScale scale, TaiTime at) {
  switch (scale) {
    case TimeScale::kGps: return 19;
    case TimeScale::kTai: return 0;
    case TimeScale::kTt: return -32.184;
    case TimeScale::kUtc: {
      const absl::StatusOr<UtcDayTime> day = UtcFromTai(at, nullptr);
      if (!day.ok()) return 37;
      const absl::StatusOr<double> leap = TaiMinusUtcSeconds(day->mjd, nullptr);
      return leap.ok() ? *leap : 37;
    }
  }
  return 0;
}

constexpr TimeScale kScales[] = {TimeScale::kGps, TimeScale::kTai, TimeScale::kUtc, TimeScale::kTt};

}  // namespace

DiagnosisSampleKeeper::DiagnosisSampleKeeper(TimeScale ihdst_scale, TimeScale ins_scale, double pairing_offset_s,
                                             double max_gap_s)
    : ihdst_scale_(ihdst_scale), ins_scale_(ins_scale), pairing_offset_s_(pairing_offset_s), max_gap_s_(max_gap_s) {}

void DiagnosisSampleKeeper::AddIhdst(const IhdstSample& s) {
  if (!s.valid) return;
  if (shifts_.empty()) {
    // Times written in B and read as A are late by (TAI − A) − (TAI − B): for a tracker epoch at
    // t the INS sample of the same instant is stamped that much later (INS file wrong) or earlier
    // (tracker file wrong).
    shifts_.push_back({.s = 0, .read_as = ins_scale_, .written_in = ins_scale_});
    for (const bool ins_file : {true, false}) {
      const TimeScale read_as = ins_file ? ins_scale_ : ihdst_scale_;
      for (const TimeScale written_in : kScales) {
        if (written_in == read_as) continue;
        const double late = TaiMinus(read_as, s.t) - TaiMinus(written_in, s.t);
        shifts_.push_back({.s = ins_file ? late : -late, .read_as = read_as, .written_in = written_in,
                           .ins_file = ins_file});
      }
    }
    double reach = max_gap_s_;
    for (const Shift& k : shifts_) reach = std::max(reach, std::abs(k.s) + max_gap_s_);
    reach_ns_ = static_cast<int64_t>(std::ceil((reach + std::abs(pairing_offset_s_)) * 1e9)) + 1'000'000'000;
  }
  if (next_keep_ns_ && s.t.ns < *next_keep_ns_) return;
  next_keep_ns_ = s.t.ns - s.t.ns % spacing_ns_ + spacing_ns_;
  pending_.push_back(s);
}

void DiagnosisSampleKeeper::AddIns(const InsSample& s) {
  ring_.push_back(s);
  while (!pending_.empty() && s.t.ns > pending_.front().t.ns + reach_ns_) {
    Resolve(pending_.front());
    pending_.pop_front();
  }
  // Older than any pending or future epoch needs.
  const int64_t oldest_needed = (pending_.empty() ? s.t.ns : pending_.front().t.ns) - reach_ns_;
  while (ring_.size() > 2 && ring_[1].t.ns < oldest_needed) ring_.pop_front();
}

void DiagnosisSampleKeeper::Finish() {
  for (const IhdstSample& s : pending_) Resolve(s);
  pending_.clear();
  ring_.clear();
}

void DiagnosisSampleKeeper::Resolve(const IhdstSample& s) {
  Epoch e{.tracker = s};
  const int64_t gap_ns = std::llround(max_gap_s_ * 1e9);
  bool any = false;
  for (const Shift& k : shifts_) {
    // As the pairing reads it (align.h): the INS sample stamped u is the instant u + τ0.
    const int64_t target = s.t.ns + std::llround((k.s - pairing_offset_s_) * 1e9);
    const auto after = std::upper_bound(ring_.begin(), ring_.end(), target,
                                        [](int64_t t, const InsSample& x) { return t < x.t.ns; });
    if (after == ring_.begin() || after == ring_.end() || target - std::prev(after)->t.ns > gap_ns ||
        after->t.ns - target > gap_ns) {
      e.ins_at_shift.emplace_back();
      continue;
    }
    e.ins_at_shift.emplace_back(std::make_pair(*std::prev(after), *after));
    any = true;
  }
  if (!any) return;
  kept_.push_back(std::move(e));
  if (kept_.size() >= kMaxKept) {
    size_t w = 0;
    for (size_t r = 0; r < kept_.size(); r += 2, ++w) {
      if (w != r) kept_[w] = std::move(kept_[r]);  // not onto itself: a self-moved vector is left empty
    }
    kept_.resize(w);
    spacing_ns_ *= 2;
  }
}

namespace {

struct Candidate {
  InputHypothesis h;
  DiagnosisCause cause;
  std::string description, fix;
  size_t shift = 0;  // index into the keeper's shifts
};

std::string ScaleName(TimeScale s) { return absl::AsciiStrToUpper(TimeScaleName(s)); }

std::vector<Candidate> Candidates(const DiagnosisSampleKeeper& kept, const TrialSettings& st,
                                  bool lat_lon_could_swap) {
  std::vector<Candidate> out;
  out.push_back({.h = {.conventions = st.conventions}, .cause = DiagnosisCause::kUnexplained,
                 .description = "the data as read"});
  const InputConventions& r = st.conventions;
  const auto with = [&](auto change) {
    InputConventions c = r;
    change(c);
    return InputHypothesis{.conventions = c};
  };
  const auto add = [&](DiagnosisCause cause, InputHypothesis h, std::string description) {
    std::string fix = InputConventionFlags(h.conventions, r);
    out.push_back({.h = std::move(h), .cause = cause, .description = std::move(description), .fix = std::move(fix)});
  };
  add(DiagnosisCause::kTrackerQuaternionFrame, with([](InputConventions& c) { c.ihdst_inverse = !c.ihdst_inverse; }),
      r.ihdst_inverse ? "the tracker's quaternions read as q_is (the attitude), not q_si"
                      : "the tracker's quaternions read as q_si (the inverse, or conjugate), not q_is");
  add(DiagnosisCause::kTrackerQuaternionOrder,
      with([](InputConventions& c) { c.ihdst_scalar_last = !c.ihdst_scalar_last; }),
      r.ihdst_scalar_last ? "the tracker's quaternions read with the scalar first (wxyz)"
                          : "the tracker's quaternions read with the scalar last (xyzw)");
  add(DiagnosisCause::kTrackerJplQuaternion, with([](InputConventions& c) {
        c.ihdst_scalar_last = !c.ihdst_scalar_last;
        c.ihdst_inverse = !c.ihdst_inverse;
      }),
      "the tracker's quaternions read as JPL's (scalar last, the inverse rotation)");
  if (st.ins_euler != true) {
    add(DiagnosisCause::kInsQuaternionFrame, with([](InputConventions& c) { c.ins_inverse = !c.ins_inverse; }),
        r.ins_inverse ? "the INS quaternions read as q_ng" : "the INS quaternions read as q_gn (the inverse)");
    add(DiagnosisCause::kInsQuaternionOrder,
        with([](InputConventions& c) { c.ins_scalar_last = !c.ins_scalar_last; }),
        r.ins_scalar_last ? "the INS quaternions read with the scalar first"
                          : "the INS quaternions read with the scalar last (xyzw)");
  }
  if (st.ins_euler != false) {
    if (!r.ins_frame_enu) {
      add(DiagnosisCause::kInsHeading, with([](InputConventions& c) { c.ins_heading_enu = !c.ins_heading_enu; }),
          r.ins_heading_enu ? "the INS yaw read as a heading (clockwise from north)"
                            : "the INS yaw read as an ENU yaw (counter-clockwise from east: heading = 90° − yaw)");
    }
    add(DiagnosisCause::kInsAngleUnit, with([](InputConventions& c) { c.ins_radians = !c.ins_radians; }),
        r.ins_radians ? "the INS angles read in degrees" : "the INS angles read in radians");
  }
  if (!r.ins_heading_enu) {
    add(DiagnosisCause::kInsFrame, with([](InputConventions& c) { c.ins_frame_enu = !c.ins_frame_enu; }),
        r.ins_frame_enu ? "the INS attitude read as NED (body forward-right-down)"
                        : "the INS attitude read as ENU (body right-forward-up in east-north-up)");
  }
  const std::vector<DiagnosisSampleKeeper::Shift>& shifts = kept.shifts();
  // The same shift from either file: pairing cannot tell which file is wrong (and Y absorbs the
  // Earth's rotation over the shift), so one trial names both.
  for (size_t k = 1; k < shifts.size(); ++k) {
    const DiagnosisSampleKeeper::Shift& s = shifts[k];
    const DiagnosisSampleKeeper::Shift* twin = nullptr;
    bool seen = false;
    for (size_t j = 1; j < shifts.size(); ++j) {
      if (j == k || std::abs(shifts[j].s - s.s) > 1e-6) continue;
      if (j < k) seen = true;
      twin = &shifts[j];
    }
    if (seen) continue;
    Candidate c{.h = {.conventions = r, .ins_shift_s = s.s}, .cause = DiagnosisCause::kTimeScale, .shift = k};
    const auto one = [](const DiagnosisSampleKeeper::Shift& x) {
      return absl::StrFormat("the %s file's %s times read as %s (--%s-time-scale %s, or its \"# time_scale:\" line)",
                             x.ins_file ? "INS" : "tracker", ScaleName(x.written_in), ScaleName(x.read_as),
                             x.ins_file ? "ins" : "ihdst", TimeScaleName(x.written_in));
    };
    c.description = absl::StrFormat("the two files' times are %.3f s apart, %s − %s at the flight's date: %s%s",
                                    std::abs(s.s), ScaleName(s.written_in), ScaleName(s.read_as), one(s),
                                    twin ? absl::StrCat(", or ", one(*twin)) : std::string());
    // Pairing across the shift is exact whichever file is wrong: the INS stamped t + s is the
    // tracker's t, so τ = −s (align.h).
    c.fix = absl::StrFormat("--time-offset-s %.9g", -s.s);
    out.push_back(std::move(c));
  }
  {
    InputHypothesis h{.conventions = r, .toggle_aberration = true};
    const bool on = st.aberration.annual || st.aberration.diurnal;
    out.push_back({.h = h, .cause = DiagnosisCause::kAberration,
                   .description = on ? "the tracker's q_is taken as already corrected for stellar aberration "
                                       "(correcting it again doubles the correction)"
                                     : "the tracker's q_is corrected for stellar aberration (annual and diurnal), "
                                       "which the tracker left in",
                   .fix = on ? "--aberration none" : "--aberration annual,diurnal"});
  }
  if (lat_lon_could_swap) {
    out.push_back({.h = {.conventions = r, .swap_lat_lon = true}, .cause = DiagnosisCause::kLatLonSwapped,
                   .description = "the INS latitude and longitude columns swapped",
                   .fix = "swap the lat_deg and lon_deg column names in the INS file's header"});
  }
  return out;
}

}  // namespace

std::vector<Trial> RunTrials(const DiagnosisSampleKeeper& kept, const TrialSettings& st) {
  std::vector<Trial> trials;
  const std::vector<DiagnosisSampleKeeper::Epoch>& epochs = kept.epochs();
  if (epochs.size() < 50 || st.eop == nullptr) return trials;
  bool lat_lon_could_swap = true;
  for (const auto& e : epochs) {
    if (e.ins_at_shift[0] && std::abs(e.ins_at_shift[0]->first.position.lon_rad) > 90 * kDegToRad) {
      lat_lon_could_swap = false;
    }
  }
  // What every trial shares: the Earth's orientation at each tracker epoch.
  std::vector<Eigen::Quaterniond> q_ei(epochs.size()), q_ei_aberration_toggled;
  ReferenceConverter converter(st.frame_model);
  for (size_t i = 0; i < epochs.size(); ++i) {
    const absl::StatusOr<EarthOrientation> eo = st.eop->At(epochs[i].tracker.t, nullptr);
    q_ei[i] = converter.Qei(epochs[i].tracker.t, eo.ok() ? *eo : EarthOrientation{});
  }
  const bool ins_euler = st.ins_euler.value_or(true);
  for (Candidate& c : Candidates(kept, st, lat_lon_could_swap)) {
    const AberrationTerms terms = c.h.toggle_aberration ? ToggledAberration(st.aberration) : st.aberration;
    ReferenceConverter corrected(st.frame_model, terms);
    std::vector<EstimationEpoch> batch;
    batch.reserve(epochs.size());
    for (size_t i = 0; i < epochs.size(); ++i) {
      const auto& e = epochs[i];
      const auto& bracket = e.ins_at_shift[c.shift];
      if (!bracket) continue;
      const IhdstSample tracker = ReadAgain(c.h, st.conventions, e.tracker);
      const InsSample a = ReadAgain(c.h, st.conventions, ins_euler, bracket->first);
      const InsSample b = ReadAgain(c.h, st.conventions, ins_euler, bracket->second);
      const double target_ns =
          static_cast<double>(tracker.t.ns) + (c.h.ins_shift_s - kept.pairing_offset_s()) * 1e9;
      const double f = std::clamp((target_ns - static_cast<double>(a.t.ns)) / static_cast<double>(b.t.ns - a.t.ns),
                                  0.0, 1.0);
      const Eigen::Quaterniond q_npg = Slerp(a.q_ng, b.q_ng, f);
      GeodeticPosition p = a.position;
      p.lat_rad += f * (b.position.lat_rad - a.position.lat_rad);
      p.lon_rad += f * (b.position.lon_rad - a.position.lon_rad);
      p.alt_m += f * (b.position.alt_m - a.position.alt_m);
      if (std::abs(p.lat_rad) > kPi / 2) continue;
      Eigen::Quaterniond q_ns;
      if (terms.any()) {
        const absl::StatusOr<EarthOrientation> eo = st.eop->At(tracker.t, nullptr);
        q_ns = corrected.Qns(tracker.t, p, eo.ok() ? *eo : EarthOrientation{}, tracker.q_is);
      } else {
        q_ns = Qne(p) * q_ei[i] * tracker.q_is;
      }
      batch.push_back(MakeEstimationEpoch(tracker.t.ns, q_ns, q_npg, Eigen::Vector3d::Zero(), st.noise, f));
    }
    Trial t{.hypothesis = c.h, .cause = c.cause, .description = c.description, .fix = c.fix};
    t.epochs = static_cast<int64_t>(batch.size());
    if (batch.size() < 50) {
      t.chi2_per_dof = INFINITY;
      trials.push_back(std::move(t));
      continue;
    }
    EstimatorOptions o;
    o.noise = st.noise;
    o.ins_error_model = InsErrorModel::None();
    DecouplingEstimator estimator(o);
    estimator.AddEpochs(batch);
    const absl::StatusOr<Estimate> est = estimator.Solve();
    if (!est.ok()) {
      t.chi2_per_dof = INFINITY;
    } else {
      t.chi2_per_dof = est->gate_rejected_all ? INFINITY : est->ChiSquarePerDof();
      t.outlier_fraction = static_cast<double>(est->outliers) / static_cast<double>(batch.size());
      t.misalignment_deg = AngleBetween(est->q_nnp, Eigen::Quaterniond::Identity()) * kRadToDeg;
    }
    trials.push_back(std::move(t));
  }
  std::sort(trials.begin() + 1, trials.end(),
            [](const Trial& a, const Trial& b) { return a.chi2_per_dof < b.chi2_per_dof; });
  return trials;
}

}  // namespace starref
