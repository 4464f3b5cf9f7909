#include "client/cli/commands.h"

#include <set>

#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace starref {
namespace {

using Flags = std::vector<absl::string_view>;

Flags Join(std::initializer_list<Flags> groups) {
  Flags all;
  for (const Flags& g : groups) all.insert(all.end(), g.begin(), g.end());
  return all;
}

// Groups of options that several commands take alike.
const Flags kFileTimeScales = {"time_scale", "ihdst_time_scale", "ins_time_scale"};
const Flags kEarthOrientation = {"eop", "eop_outside", "dut1", "xp", "yp"};
const Flags kNoise = {"ihdst_noise_arcsec", "ins_noise_deg"};
const Flags kEstimation = {"method",    "estimate_time_offset", "time_offset_s",
                           "max_gap_s", "outlier_sigma",        "time_offset_search_s"};
const Flags kVerdict = {"max_chi2_per_dof",     "max_outlier_fraction",    "max_misalignment_deg",
                        "max_eop_days_outside", "max_time_offset_sigma_s", "min_epochs"};
const Flags kConnection = {"server", "token_file", "ca", "cert", "key", "call_deadline_s"};
const Flags kRemoteFlight = {"ihdst",     "ins",           "flight_id",   "session",
                             "retry_for", "batch_samples", "frame_model", "aberration"};

}  // namespace

const std::vector<CommandSpec>& Commands() {
  static const std::vector<CommandSpec>* commands = new std::vector<CommandSpec>{
      {"convert", "convert --in F [--out F] [--server ADDR]", "inertial -> NED conversion of a CSV file",
       Join({{"in", "out", "time_scale", "frame_model", "aberration"}, kEarthOrientation, kConnection})},
      {"estimate", "estimate --ihdst F --ins F", "the attitude assessment; summary JSON on stdout",
       Join({{"ihdst", "ins", "errors_out", "frame_model", "aberration"},
             kFileTimeScales,
             kEarthOrientation,
             kNoise,
             kEstimation,
             kVerdict})},
      {"simulate", "simulate --out DIR", "a simulated flight: ihdst.csv, ins.csv, truth.json",
       Join({{"out", "profile", "duration_s", "ihdst_rate_hz", "ins_rate_hz", "seed", "installation_deg",
              "misalignment_deg", "ins_time_offset_s", "outlier_fraction", "outlier_deg", "paper_noise", "random_signs",
              "ins_quaternion", "start_utc", "start_position", "time_scale", "frame_model"},
             kEarthOrientation,
             kNoise})},
      {"submit", "submit --server ADDR --ihdst F --ins F", "the assessment through a server",
       Join({kConnection, kRemoteFlight, kFileTimeScales, kEarthOrientation, kNoise, kEstimation, kVerdict})},
      {"stream", "stream --server ADDR --ihdst F --ins F [--rate X] [--retry-for S] [--session ID]",
       "live replay, a JSON line per running estimate",
       Join({kConnection, kRemoteFlight, {"rate"}, kFileTimeScales, kEarthOrientation, kNoise, kEstimation, kVerdict})},
      {"sessions", "sessions list|get ID|delete ID --server ADDR", "the server's sessions", kConnection},
      {"summary", "summary --session ID --server ADDR", "a finalised session's summary JSON",
       Join({kConnection, {"session"}})},
      {"health", "health --server ADDR [--service NAME]",
       "grpc.health.v1: prints SERVING (exit 0) or the status (exit 1)", Join({kConnection, {"service"}})},
      {"errors", "errors --session ID --server ADDR --out F", "a finalised session's per-epoch attitude errors",
       Join({kConnection, {"session", "out"}})},
  };
  return *commands;
}

const CommandSpec* FindCommand(absl::string_view name) {
  for (const CommandSpec& c : Commands()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string UsageText() {
  std::string text = "starref COMMAND [flags]\n\nCommands:\n";
  for (const CommandSpec& c : Commands()) {
    if (c.synopsis.size() <= 40) {
      absl::StrAppendFormat(&text, "  %-40s %s\n", c.synopsis, c.purpose);
    } else {
      absl::StrAppendFormat(&text, "  %s\n  %-40s %s\n", c.synopsis, "", c.purpose);
    }
  }
  absl::StrAppend(&text, "\nFlags use hyphens (--time-scale) or underscores (--time_scale); see docs/cli.md.");
  return text;
}

absl::Status CheckCommandTable() {
  std::set<absl::string_view> named;
  for (const CommandSpec& c : Commands()) {
    for (absl::string_view f : c.flags) {
      if (absl::FindCommandLineFlag(f) == nullptr) {
        return absl::InternalError(absl::StrFormat("command %s names --%s, which is not defined", c.name, f));
      }
      named.insert(f);
    }
  }
  std::vector<std::string> orphans;
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (absl::StrContains(flag->Filename(), "client/cli/") &&
        !named.contains(name))
      orphans.emplace_back(name);
  }
  if (!orphans.empty()) {
    return absl::InternalError(absl::StrCat("no command takes --", absl::StrJoin(orphans, ", --")));
  }
  return absl::OkStatus();
}

}  // namespace starref
