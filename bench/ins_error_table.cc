// ins_error_table — the installation error X over many seeds of 1-hour flights whose INS errs as a
// real one does (white noise, a Gauss–Markov process and a Schuler oscillation, bench/README in
// docs/accuracy.md "A real INS's error"), with the INS declared only by its white level: the RMS of
// err/σ (σ honest: 0.8–1.25), the largest |err|/σ, σ itself, the outliers, and the std of the
// attitude error after compensation against the injected error's own std; prints docs/accuracy.md's
// table rows.
//
//   ins_error_table [SEEDS [MODEL [DURATION_S]]]   (default 50, auto, 3600)
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/assessment.h"
#include "core/estimation.h"
#include "core/ins_error_model.h"
#include "core/sim.h"
#include "core/units.h"

namespace starref {
namespace {

struct Case {
  const char* label;
  double white_deg, gm_sigma_deg, gm_tau_s, schuler_deg;
};

double Std(const std::vector<double>& v) {
  double mean = 0, m2 = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  for (double x : v) m2 += (x - mean) * (x - mean);
  return std::sqrt(m2 / static_cast<double>(v.size() - 1));
}

void Row(const Case& k, int seeds, const InsErrorModel& model, double duration_s) {
  double sum_z2 = 0, max_z = 0, max_sigma = 0, max_outlier = 0, worst_std_ratio = 0, worst_raw_ratio = 0, max_err = 0;
  int n_z = 0, with_process = 0;
  for (int s = 0; s < seeds; ++s) {
    SimulationConfig c;
    c.duration_s = duration_s;
    c.seed = 5000 + s;
    c.installation = {0.4572 * kDegToRad, -0.0146 * kDegToRad, 0.3003 * kDegToRad};
    c.misalignment = {-0.0782 * kDegToRad, 0.4157 * kDegToRad, 0.2922 * kDegToRad};
    c.noise.ins_euler_rad = Eigen::Vector3d::Constant(k.white_deg * kDegToRad);
    c.ins_error = InsErrorModel::Fixed(k.gm_sigma_deg * kDegToRad, k.gm_tau_s, k.schuler_deg * kDegToRad);
    std::vector<EstimationEpoch> with_psi;  // noise-free, with ψ
    const std::vector<EstimationEpoch> epochs = SimulateEpochs(c, &with_psi);
    // Y₀ takes the flight's mean of ψ: the error left is ψ − ψ̄ and the white noise.
    const InsErrorRealisation psi(c.ins_error, c.duration_s + 1, c.seed);
    Eigen::Vector3d psi_mean = Eigen::Vector3d::Zero();
    for (const EstimationEpoch& ep : epochs) psi_mean += psi.At(static_cast<double>(ep.t_ns - c.start.ns) * 1e-9);
    psi_mean /= static_cast<double>(epochs.size());
    SimulationConfig clean = c;
    clean.ins_error = InsErrorModel::None();
    clean.noise_free = true;
    std::vector<EstimationEpoch> truth;
    SimulateEpochs(clean, &truth);
    DecouplingEstimator est({.method = EstimationMethod::kMle, .noise = c.noise, .ins_error_model = model});
    est.AddEpochs(epochs);
    const Estimate e = *est.Solve();
    if (e.ins_error && e.ins_error->used.HasProcess()) ++with_process;
    const EulerZyx x = EulerFromQuaternion(e.q_sg);
    const double err[3] = {WrapPi(x.roll - c.installation.roll), WrapPi(x.pitch - c.installation.pitch),
                           WrapPi(x.yaw - c.installation.yaw)};
    for (int a = 0; a < 3; ++a) {
      const double z = err[a] / e.x_euler_sigma_rad[a];
      sum_z2 += z * z;
      ++n_z;
      max_z = std::max(max_z, std::abs(z));
      max_err = std::max(max_err, std::abs(err[a]));
      max_sigma = std::max(max_sigma, e.x_euler_sigma_rad[a]);
    }
    max_outlier = std::max(max_outlier, static_cast<double>(e.outliers) / static_cast<double>(epochs.size()));
    std::vector<double> after[3], injected[3], raw[3];
    for (size_t i = 0; i < epochs.size(); ++i) {
      if (est.outlier_flags()[i]) continue;
      const EulerZyx a = AfterCompensationError(epochs[i].q_ns, epochs[i].q_npg, e.q_sg, e.q_nnp);
      const EulerZyx b = EulerFromQuaternion(epochs[i].q_npg), w = EulerFromQuaternion(with_psi[i].q_npg);
      const double t_s = static_cast<double>(epochs[i].t_ns - c.start.ns) * 1e-9;
      const Eigen::Quaterniond y = QuaternionFromEuler(c.misalignment);
      const EulerZyx centred = EulerFromQuaternion(y.conjugate() * ExpSo3(-(psi.At(t_s) - psi_mean)) * y *
                                                   truth[i].q_npg);
      const EulerZyx t = EulerFromQuaternion(truth[i].q_npg);
      after[0].push_back(a.roll), after[1].push_back(a.pitch), after[2].push_back(a.yaw);
      raw[0].push_back(WrapPi(b.roll - t.roll)), raw[1].push_back(WrapPi(b.pitch - t.pitch));
      raw[2].push_back(WrapPi(b.yaw - t.yaw));
      injected[0].push_back(WrapPi(centred.roll - t.roll) + WrapPi(b.roll - w.roll));
      injected[1].push_back(WrapPi(centred.pitch - t.pitch) + WrapPi(b.pitch - w.pitch));
      injected[2].push_back(WrapPi(centred.yaw - t.yaw) + WrapPi(b.yaw - w.yaw));
    }
    if (std::getenv("INS_TABLE_VERBOSE") != nullptr) {
      std::printf("seed %d: after std %.5f %.5f %.5f injected %.5f %.5f %.5f deg; X err %.2f %.2f %.2f sigma %.2f %.2f %.2f arcsec; model %s white %.5f %.5f %.5f\n",
                  s, Std(after[0]) * kRadToDeg, Std(after[1]) * kRadToDeg, Std(after[2]) * kRadToDeg,
                  Std(injected[0]) * kRadToDeg, Std(injected[1]) * kRadToDeg, Std(injected[2]) * kRadToDeg,
                  err[0] * kRadToArcsec, err[1] * kRadToArcsec, err[2] * kRadToArcsec,
                  e.x_euler_sigma_rad[0] * kRadToArcsec, e.x_euler_sigma_rad[1] * kRadToArcsec,
                  e.x_euler_sigma_rad[2] * kRadToArcsec,
                  e.ins_error ? FormatInsErrorModel(e.ins_error->used).c_str() : "-",
                  e.ins_error ? e.ins_error->white_euler_rad[0] * kRadToDeg : 0.0,
                  e.ins_error ? e.ins_error->white_euler_rad[1] * kRadToDeg : 0.0,
                  e.ins_error ? e.ins_error->white_euler_rad[2] * kRadToDeg : 0.0);
    }
    for (int a = 0; a < 3; ++a) {
      worst_std_ratio = std::max(worst_std_ratio, std::abs(Std(after[a]) / Std(injected[a]) - 1));
      worst_raw_ratio = std::max(worst_raw_ratio, std::abs(Std(after[a]) / Std(raw[a]) - 1));
    }
  }
  std::printf("| %s | %.2f | %.2f | %.2f | %.2f | %.2f%% | %.1f%% | %.1f%% | %d/%d |\n", k.label,
              std::sqrt(sum_z2 / n_z), max_z, max_err * kRadToArcsec, max_sigma * kRadToArcsec, 100 * max_outlier,
              100 * worst_std_ratio, 100 * worst_raw_ratio, with_process, seeds);
  std::fflush(stdout);
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 50;
  const absl::StatusOr<InsErrorModel> model = ParseInsErrorModel(argc > 2 ? argv[2] : "auto");
  if (!model.ok()) {
    std::fprintf(stderr, "%s\n", std::string(model.status().message()).c_str());
    return 2;
  }
  const double duration_s = argc > 3 ? std::atof(argv[3]) : 3600;
  std::printf("# %d seeds of %.0f s flights, aircraft profile, IHDST 1\", 10\"; model %s\n", seeds, duration_s,
              FormatInsErrorModel(*model).c_str());
  std::printf("| INS error (white; Gauss–Markov σ/τ; Schuler) | RMS err/σ | max |err|/σ | max |err| ″ | max σ ″ | "
              "max outliers | max |AME std / (ψ − ψ̄) std − 1| | max |AME std / injected std − 1| | process found |\n"
              "|---|---|---|---|---|---|---|---|---|\n");
  const Case cases[] = {
      {"0.002°; 0.01°/600 s; 0.008°", 0.002, 0.01, 600, 0.008},
      {"0.003°; 0.02°/1,200 s; 0.015°", 0.003, 0.02, 1200, 0.015},
      {"0.002°; 0.02°/600 s; 0.015°", 0.002, 0.02, 600, 0.015},
      {"0.003°; 0.01°/1,200 s; 0.008°", 0.003, 0.01, 1200, 0.008},
      {"0.002°; white only", 0.002, 0, 600, 0},
  };
  const char* only = std::getenv("INS_TABLE_CASE");  // run one row: its index
  for (size_t i = 0; i < std::size(cases); ++i) {
    if (only == nullptr || std::atoi(only) == static_cast<int>(i)) Row(cases[i], seeds, *model, duration_s);
  }
  return 0;
}
