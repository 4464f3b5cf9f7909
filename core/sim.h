// sim.h — a flight simulator for tests, benchmarks and `starref simulate`.
//
// A true INS-body attitude C_g^n(t) follows a profile; the tracker sees A = C_g^n Xᵀ, the INS
// reports B = Yᵀ C_g^n (design §6). The tracker's q_is is made through the full frame chain,
// q_is = q_ni(t)* ⊗ q_A, with rotation-vector noise in the s frame (σ_cross, σ_cross, σ_about);
// the INS reports Euler angles with white noise on each, stamped on its own clock (a sample
// stamped u describes the instant u + τ). An INS error model adds a slow navigation-frame
// misalignment ψ(t), as a strapdown INS errs: B = (Exp(ψ) Y)ᵀ C_g^n. Optional random quaternion signs and gross tracker
// outliers (a rotation of `outlier_deg` about a random axis). Deterministic for a given seed.
#ifndef STARREF_CORE_SIM_H_
#define STARREF_CORE_SIM_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/align.h"
#include "core/eop.h"
#include "core/estimation.h"
#include "core/frames.h"
#include "core/ins_error_model.h"
#include "core/noise_model.h"

namespace starref {

enum class SimProfile {
  kAircraft,   // climb, figure-8 turns with coordinated banking, pitch oscillation, a sideward segment
  kYawOnly,    // level flight with yaw-only turns
  kConstant,   // constant attitude
  kDither,     // yaw-only turns with ±0.1° roll and pitch dithering
  kPitchOnly,  // a constant heading, wings level, pitching ±6° (period 23 s)
};

absl::StatusOr<SimProfile> ParseSimProfile(absl::string_view name);  // aircraft|yaw-only|constant|dither|pitch-only
absl::string_view SimProfileName(SimProfile p);

struct SimulationConfig {
  SimProfile profile = SimProfile::kAircraft;
  double duration_s = 300;
  double ihdst_rate_hz = 25;
  double ins_rate_hz = 100;
  double ihdst_phase_s = 0.0031;  // IHDST epochs offset from the INS grid
  TaiTime start{(58715 - kMjdTaiEpoch) * kNanosPerDay + (72000 + 37) * kNanosPerSecond};  // 2019-08-20T20:00:00 UTC
  GeodeticPosition start_position{34.2 * 0.017453292519943295, 108.9 * 0.017453292519943295, 4000};
  double speed_mps = 150;
  EulerZyx installation;  // X = C_g^s
  EulerZyx misalignment;  // Y = C_n'^n
  NoiseModel noise = NoiseModel::Default();
  // The INS's slow error ψ(t) (kFixed: its process; none: no slow error). Drawn from a random
  // stream of its own, so that the rest of a flight is the same with or without it.
  InsErrorModel ins_error = InsErrorModel::None();
  bool noise_free = false;
  double ins_time_offset_s = 0;
  double outlier_fraction = 0;
  double outlier_deg = 0.3;
  bool random_signs = true;
  uint64_t seed = 1;
  FrameModel frame_model = FrameModel::kIau2006;
};

// The paper's simulated experiment (Sensors 17, 2285, §4.1): X = (0.4572, −0.0146, 0.3003)°,
// Y = (−0.0782, 0.4157, 0.2922)° (roll, pitch, yaw), 25 Hz, 300 s, IHDST 5·N″ isotropic and
// INS 0.01·N° per angle, on the aircraft profile (the paper does not give its motion).
SimulationConfig PaperExperiment(int noise_factor, uint64_t seed);

struct SimulatedFlight {
  std::vector<IhdstSample> ihdst;
  std::vector<InsSample> ins;
  std::vector<bool> ihdst_outlier;  // which IHDST epochs were made gross outliers
  Eigen::Quaterniond q_sg, q_nnp;   // the truth
};

// Simulates a whole flight through the frame chain with `eop` (may be null: zero UT1−UTC).
absl::StatusOr<SimulatedFlight> SimulateFlight(const SimulationConfig& config, const EarthOrientationProvider* eop);

// Simulates estimator epochs directly in the navigation frame: A and B at each IHDST epoch with
// the configured noise and no interpolation (so that the INS noise at an epoch is exactly the
// configured one, as the Cramér–Rao bound assumes). `noise_free_epochs`, if not null, receives
// the same epochs without noise.
std::vector<EstimationEpoch> SimulateEpochs(const SimulationConfig& config,
                                            std::vector<EstimationEpoch>* noise_free_epochs = nullptr);

// A drawn realisation of an InsErrorModel's process: ψ(t) in the navigation frame (rad), for t in
// [0, duration_s] (held beyond), on a 50 ms grid interpolated linearly. Each Gauss–Markov axis
// starts from its stationary distribution; each Schuler axis has a uniform random phase.
class InsErrorRealisation {
 public:
  InsErrorRealisation(const InsErrorModel& model, double duration_s, uint64_t seed);
  Eigen::Vector3d At(double t_s) const;
  bool empty() const { return psi_.empty(); }

 private:
  static constexpr double kStepS = 0.05;
  std::vector<Eigen::Vector3d> psi_;
};

// The true INS-body attitude q_gn (C_g^n) and body rate of a profile at `t_s` seconds.
Eigen::Quaterniond ProfileAttitude(SimProfile profile, double t_s, double speed_mps);

}  // namespace starref

#endif  // STARREF_CORE_SIM_H_
