#include "client/cli/commands.h"

#include <algorithm>
#include <cctype>
#include <set>

#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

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
const Flags kInputChecks = {"quaternion_norm_tolerance", "ihdst_quaternion_frame", "ihdst_quaternion_order",
                            "ins_quaternion_frame",      "ins_quaternion_order",   "ins_heading",
                            "ins_angle_unit",            "ins_frame"};
const Flags kEarthOrientation = {"eop", "eop_outside", "dut1", "xp", "yp"};
const Flags kNoise = {"ihdst_noise_arcsec", "ins_noise_deg"};
const Flags kEstimation = {"method",        "estimate_time_offset", "time_offset_s",   "max_gap_s",
                           "outlier_sigma", "time_offset_search_s", "ins_error_model", "estimate_clock_drift"};
const Flags kVerdict = {"max_chi2_per_dof",     "max_outlier_fraction",    "max_misalignment_deg",
                        "max_eop_days_outside", "max_time_offset_sigma_s", "min_epochs",
                        "ins_spec"};
const Flags kConnection = {"server", "token_file", "ca", "cert", "key", "call_deadline_s", "connect_timeout_s"};
const Flags kRemoteFlight = {"ihdst",     "ins",           "flight_id",   "session",    "readers",
                             "retry_for", "batch_samples", "frame_model", "aberration", "format"};

// What every command that assesses a flight takes: how to read its files and how to judge it.
Flags Assessment() { return Join({kFileTimeScales, kInputChecks, kEarthOrientation, kNoise, kEstimation, kVerdict}); }

}  // namespace

const std::vector<absl::string_view>& ConnectionFlags() { return kConnection; }

const std::vector<CommandSpec>& Commands() {
  static const std::vector<CommandSpec>* commands = new std::vector<CommandSpec>{
      {"convert", "convert --in F [--out F] [--server ADDR]", "inertial -> NED conversion of a CSV file",
       "starref convert --in flight.csv --out flight-ned.csv --time-scale gps --eop eopc04.txt",
       Join({{"in", "out", "position", "time_scale", "frame_model", "aberration"},
             kInputChecks,
             kEarthOrientation,
             kConnection})},
      {"estimate", "estimate --ihdst F --ins F", "the attitude assessment; the summary on stdout",
       "starref estimate --ihdst ihdst.csv --ins ins.csv --eop eopc04.txt --errors-out errors.csv",
       Join({{"ihdst", "ins", "errors_out", "reference_out", "reference_frame", "flight_id", "frame_model",
              "aberration", "format"},
             Assessment()})},
      {"simulate", "simulate --out DIR", "a simulated flight: ihdst.csv, ins.csv, truth.json",
       "starref simulate --out /tmp/flight --duration-s 600 --seed 11",
       Join({{"out", "profile", "duration_s", "ihdst_rate_hz", "ins_rate_hz", "seed", "installation_deg",
              "misalignment_deg", "ins_time_offset_s", "outlier_fraction", "outlier_deg", "paper_noise", "random_signs",
              "ins_quaternion", "start_utc", "start_position", "time_scale", "frame_model", "ins_error_model"},
             kEarthOrientation,
             kNoise})},
      {"submit", "submit --server ADDR --ihdst F --ins F", "the assessment through a server",
       "starref submit --server 127.0.0.1:50051 --ihdst ihdst.csv --ins ins.csv --flight-id F-042",
       Join({kConnection, kRemoteFlight, Assessment()})},
      {"stream", "stream --server ADDR --ihdst F --ins F [--rate X] [--retry-for S] [--session ID]",
       "live replay, a JSON line per running estimate",
       "starref stream --server 127.0.0.1:50051 --ihdst ihdst.csv --ins ins.csv --rate 1 --retry-for 300",
       Join({kConnection, kRemoteFlight, {"rate"}, Assessment()})},
      {"watch", "watch --session ID --server ADDR", "a session's running estimates until it is finalised",
       "starref watch --server 127.0.0.1:50051 --session s0000000001-8f3a2c1d4e5b6a79 --format text",
       Join({kConnection, {"session", "format", "retry_for"}})},
      {"finalize", "finalize --session ID --server ADDR", "ends a session's ingest; its summary",
       "starref finalize --server 127.0.0.1:50051 --session s0000000001-8f3a2c1d4e5b6a79",
       Join({kConnection, {"session", "format"}})},
      {"sessions", "sessions list|get ID|delete ID --server ADDR", "the server's sessions",
       "starref sessions list --server 127.0.0.1:50051 --format text", Join({kConnection, {"format"}})},
      {"summary", "summary --session ID --server ADDR", "a finalised session's summary",
       "starref summary --server 127.0.0.1:50051 --session s0000000001-8f3a2c1d4e5b6a79",
       Join({kConnection, {"session", "format"}})},
      {"health", "health --server ADDR [--service NAME]",
       "grpc.health.v1: prints SERVING (exit 0) or the status (exit 1)", "starref health --server 127.0.0.1:50051",
       Join({kConnection, {"service"}})},
      {"report", "report --out F.html (--session ID --server ADDR | --ihdst F --ins F)",
       "the flight report: one HTML file, its charts and data inside, opening with no network",
       "starref report --server 127.0.0.1:50051 --session s0000000001-8f3a2c1d4e5b6a79 --out F-042.html",
       Join({{"out", "session", "web_root", "ihdst", "ins", "flight_id", "frame_model", "aberration"},
             kConnection,
             Assessment()})},
      {"errors", "errors --session ID --server ADDR [--out F]", "a finalised session's per-epoch attitude errors, CSV",
       "starref errors --server 127.0.0.1:50051 --session s0000000001-8f3a2c1d4e5b6a79 --out errors.csv",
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

namespace {

std::string Hyphenated(absl::string_view flag) {
  std::string name(flag);
  std::replace(name.begin(), name.end(), '_', '-');
  return name;
}

// The flag's help without a leading "estimate: " or "submit, stream: " (the commands it serves,
// which help per command already says).
absl::string_view OwnHelp(absl::string_view help) {
  const size_t colon = help.find(": ");
  if (colon == absl::string_view::npos) return help;
  for (absl::string_view word : absl::StrSplit(help.substr(0, colon), ", ")) {
    if (FindCommand(word) == nullptr && word != "remote commands" && word != "verdict") return help;
  }
  return help.substr(colon + 2);
}

// Abseil's own flags, which every command takes.
bool IsAbseilFlag(absl::string_view name) {
  return name == "flagfile" || name == "fromenv" || name == "tryfromenv" || name == "undefok" || name == "version" ||
         name == "help" || name == "helpfull" || name == "helpshort" || name == "helpon" || name == "helpmatch" ||
         name == "helppackage" || name == "only_check_args";
}

}  // namespace

std::string CommandHelp(const CommandSpec& command) {
  std::string text = absl::StrCat("starref ", command.synopsis, "\n  ", command.purpose, "\n\nOptions:\n");
  for (absl::string_view f : command.flags) {
    const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(f);
    if (flag == nullptr) continue;
    const std::string default_value = flag->DefaultValue();
    absl::StrAppendFormat(&text, "  --%-26s %s", Hyphenated(f), OwnHelp(flag->Help()));
    if (!default_value.empty()) absl::StrAppendFormat(&text, " [%s]", default_value);
    text += "\n";
  }
  absl::StrAppend(&text, "\nExample:\n  ", command.example, "\n");
  return text;
}

absl::Status CheckFlagsBelongTo(const CommandSpec& command, const std::vector<std::string>& args) {
  for (size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--") break;
    if (a.size() < 2 || a[0] != '-' || !std::isalpha(static_cast<unsigned char>(a[a[1] == '-' ? 2 : 1]))) continue;
    absl::string_view name = absl::string_view(a).substr(a[1] == '-' ? 2 : 1);
    name = name.substr(0, name.find('='));
    if (IsAbseilFlag(name)) continue;
    const auto takes = [&](const CommandSpec& c, absl::string_view n) {
      return std::find(c.flags.begin(), c.flags.end(), n) != c.flags.end();
    };
    // A boolean given as --noname.
    absl::string_view bare = name;
    if (!takes(command, name) && absl::ConsumePrefix(&bare, "no") && takes(command, bare)) continue;
    if (takes(command, name)) continue;
    // The commands that take it, nearest first (the most options in common with this one).
    std::vector<std::pair<int, absl::string_view>> nearest;
    for (const CommandSpec& c : Commands()) {
      if (!takes(c, name) && !takes(c, bare)) continue;
      int shared = 0;
      for (absl::string_view f : c.flags) shared += takes(command, f) ? 1 : 0;
      nearest.emplace_back(-shared, c.name);
    }
    std::stable_sort(nearest.begin(), nearest.end());
    std::vector<absl::string_view> others;
    for (size_t k = 0; k < nearest.size() && k < 2; ++k) others.push_back(nearest[k].second);
    return absl::InvalidArgumentError(
        absl::StrFormat("%s does not take --%s%s", command.name, Hyphenated(name),
                        others.empty() ? "" : absl::StrCat("; did you mean ", absl::StrJoin(others, " or "), "?")));
  }
  return absl::OkStatus();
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
    if (absl::StrContains(flag->Filename(), "client/cli/") && !named.contains(name)) orphans.emplace_back(name);
  }
  if (!orphans.empty()) {
    return absl::InternalError(absl::StrCat("no command takes --", absl::StrJoin(orphans, ", --")));
  }
  return absl::OkStatus();
}

}  // namespace starref
