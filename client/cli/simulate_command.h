// simulate_command.h — `starref simulate --out DIR …`: writes ihdst.csv, ins.csv and truth.json
// (design §9) from core/sim.
#ifndef STARREF_CLIENT_CLI_SIMULATE_COMMAND_H_
#define STARREF_CLIENT_CLI_SIMULATE_COMMAND_H_

#include <string>

#include "absl/status/status.h"
#include "core/eop.h"
#include "core/sim.h"
#include "core/time.h"

namespace starref {

struct SimulateOutput {
  std::string dir;
  TimeScale time_scale = TimeScale::kGps;
  bool ins_quaternion = false;  // INS attitude as qw..qz instead of Euler angles
  // The Earth orientation the simulated world had (EopChoice::Identity): each file's
  // "# earth_orientation:" line and truth.json's "earth_orientation".
  std::string earth_orientation;
};

absl::Status RunSimulate(const SimulationConfig& config, const SimulateOutput& output,
                         const EarthOrientationProvider& eop);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_SIMULATE_COMMAND_H_
