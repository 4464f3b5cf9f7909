// accuracy_table — the paper's simulated experiment (Sensors 17, 2285, §4.1) reproduced beside
// the Cramér–Rao bound and our Monte Carlo RMS, for both methods; prints docs/accuracy.md's tables.
//
//   accuracy_table [TRIALS]   (Monte Carlo trials per row, default 100)
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/estimation.h"
#include "core/sim.h"
#include "core/units.h"

namespace starref {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Vector6d Errors(const Estimate& e, const SimulationConfig& c) {
  const EulerZyx x = EulerFromQuaternion(e.q_sg), y = EulerFromQuaternion(e.q_nnp);
  Vector6d v;
  v << WrapPi(x.roll - c.installation.roll), WrapPi(x.pitch - c.installation.pitch), WrapPi(x.yaw - c.installation.yaw),
      WrapPi(y.roll - c.misalignment.roll), WrapPi(y.pitch - c.misalignment.pitch), WrapPi(y.yaw - c.misalignment.yaw);
  return v;
}

Estimate Solve(const SimulationConfig& c, EstimationMethod m) {
  DecouplingEstimator est({.method = m, .noise = c.noise, .refine_running = false});
  est.AddEpochs(SimulateEpochs(c));
  return *est.Solve();
}

void Row(const char* label, SimulationConfig c, int trials, int paper_repeats) {
  std::vector<EstimationEpoch> exact;
  SimulationConfig noise_free = c;
  noise_free.noise_free = true;
  SimulateEpochs(noise_free, &exact);
  const CramerRaoBound crlb =
      ComputeCramerRaoBound(exact, QuaternionFromEuler(c.installation), QuaternionFromEuler(c.misalignment), c.noise);
  Vector6d bound;
  bound << crlb.x_euler_sigma_rad, crlb.y_euler_sigma_rad;
  std::printf("| %s | %.2f–%.2f |", label, bound.minCoeff() * kRadToArcsec, bound.maxCoeff() * kRadToArcsec);
  for (EstimationMethod m : {EstimationMethod::kCls, EstimationMethod::kMle}) {
    Vector6d paper_mean = Vector6d::Zero(), rms = Vector6d::Zero();
    for (int r = 0; r < paper_repeats; ++r) {
      c.seed = 100 + r;
      paper_mean += Errors(Solve(c, m), c) / paper_repeats;
    }
    for (int t = 0; t < trials; ++t) {
      c.seed = 10000 + t;
      rms += Errors(Solve(c, m), c).cwiseAbs2() / trials;
    }
    rms = rms.cwiseSqrt();
    const Vector6d ratio = rms.cwiseQuotient(bound);
    std::printf(" %.2e | %.2f–%.2f | %.2f–%.2f |", paper_mean.cwiseAbs().maxCoeff() * kRadToDeg,
                rms.minCoeff() * kRadToArcsec, rms.maxCoeff() * kRadToArcsec, ratio.minCoeff(), ratio.maxCoeff());
  }
  std::printf("\n");
  std::fflush(stdout);
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) {
  using namespace starref;
  const int trials = argc > 1 ? std::max(2, std::atoi(argv[1])) : 100;
  std::printf(
      "Aircraft-like figure-8, 25 Hz, 300 s; %d Monte Carlo trials a row; \"paper\" = max |mean of 5 repeats| over the "
      "six angles (the paper's claim: < 2e-3°).\n\n",
      trials);
  std::printf(
      "| noise | CRLB 1σ (″) | CLS paper-style max \\|error\\| (°) | CLS RMS (″) | CLS RMS / CRLB | MLE paper-style "
      "max \\|error\\| (°) | MLE RMS (″) | MLE RMS / CRLB |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (int n = 1; n <= 5; ++n) {
    Row(("paper N = " + std::to_string(n) + " (IHDST " + std::to_string(5 * n) + "″, INS " + std::to_string(n) +
         "×0.01°)")
            .c_str(),
        PaperExperiment(n, 0), trials, 5);
  }
  SimulationConfig real = PaperExperiment(1, 0);
  real.noise.ihdst_cross_rad = 1 * kArcsecToRad;
  real.noise.ihdst_about_rad = 10 * kArcsecToRad;
  Row("IHDST 1″/10″, INS 0.01°", real, trials, 5);
  real.noise.ins_euler_rad = Eigen::Vector3d::Constant(0.001 * kDegToRad);
  Row("IHDST 1″/10″, INS 0.001°", real, trials, 5);
  return 0;
}
