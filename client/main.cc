// starref — the command line (DESIGN §9). Offline commands use the core directly.
//
//   starref convert --in F --out F [--time-scale gps|tai|utc|tt] [--frame-model iau2006|paper]
//                   [--eop FILE] [--dut1 S] [--xp ARCSEC] [--yp ARCSEC] [--eop-outside nearest|error]
//                   [--aberration none|all|annual,diurnal,vehicle]
//
// Flags are spelled with hyphens as in DESIGN §9 (--time-scale); Abseil's underscore spelling
// (--time_scale) is accepted too. A failure prints one line naming the file, line, column or
// field at fault to stderr and exits 1; bad usage exits 2.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "client/convert_command.h"
#include "client/file_util.h"
#include "core/status_macros.h"

ABSL_FLAG(std::string, in, "", "input CSV file (convert)");
ABSL_FLAG(std::string, out, "", "output CSV file (convert); '-' or empty for standard output");
ABSL_FLAG(std::string, time_scale, "gps", "time scale of the input times: gps, tai, utc or tt");
ABSL_FLAG(std::string, frame_model, "iau2006", "inertial to Earth model: iau2006 or paper");
ABSL_FLAG(std::string, eop, "", "IERS Earth orientation file (14 C04 or finals2000A)");
ABSL_FLAG(std::string, eop_outside, "nearest",
          "for times outside the --eop table: nearest (warn, use the nearest row) or error");
ABSL_FLAG(std::string, aberration, "none",
          "correct q_is for stellar aberration: none, all, or any of annual,diurnal,vehicle");
ABSL_FLAG(std::string, dut1, "", "constant UT1-UTC in seconds (overrides the table)");
ABSL_FLAG(std::string, xp, "", "constant polar motion x in arcseconds (overrides the table)");
ABSL_FLAG(std::string, yp, "", "constant polar motion y in arcseconds (overrides the table)");

namespace starref {
namespace {

constexpr char kUsage[] =
    "starref COMMAND [flags]\n\n"
    "Commands:\n"
    "  convert --in F --out F   inertial -> NED conversion of a CSV file (DESIGN section 9)\n\n"
    "Flags use hyphens (--time-scale) or underscores (--time_scale).";

// Abseil flag names cannot contain '-': rewrite "--time-scale=x" to "--time_scale=x".
std::vector<std::string> NormalizeFlagSpelling(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  bool after_terminator = false;
  for (size_t i = 1; i < args.size(); ++i) {
    std::string& a = args[i];
    if (a == "--") after_terminator = true;
    if (after_terminator || a.size() < 3 || a[0] != '-') continue;
    const size_t start = a[1] == '-' ? 2 : 1;
    const size_t end = std::min(a.find('='), a.size());
    for (size_t k = start; k < end; ++k) {
      if (a[k] == '-') a[k] = '_';
    }
  }
  return args;
}

absl::StatusOr<std::optional<double>> OptionalNumberFlag(const std::string& value,
                                                         const char* name) {
  if (value.empty()) return std::optional<double>();
  double v = 0;
  if (!absl::SimpleAtod(value, &v) || !std::isfinite(v)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--%s = \"%s\"; must be a finite number", name, value));
  }
  return std::optional<double>(v);
}

absl::Status Convert(Warnings* warnings) {
  ConvertOptions options;
  ASSIGN_OR_RETURN(options.time_scale, ParseTimeScale(absl::GetFlag(FLAGS_time_scale)));
  ASSIGN_OR_RETURN(options.frame_model, ParseFrameModel(absl::GetFlag(FLAGS_frame_model)));
  ASSIGN_OR_RETURN(options.eop_outside, ParseEopOutsidePolicy(absl::GetFlag(FLAGS_eop_outside)));
  ASSIGN_OR_RETURN(options.aberration, ParseAberrationTerms(absl::GetFlag(FLAGS_aberration)));
  ASSIGN_OR_RETURN(options.eop_constants.dut1_s, OptionalNumberFlag(absl::GetFlag(FLAGS_dut1), "dut1"));
  ASSIGN_OR_RETURN(options.eop_constants.xp_arcsec, OptionalNumberFlag(absl::GetFlag(FLAGS_xp), "xp"));
  ASSIGN_OR_RETURN(options.eop_constants.yp_arcsec, OptionalNumberFlag(absl::GetFlag(FLAGS_yp), "yp"));
  std::optional<EopTable> table;
  if (const std::string path = absl::GetFlag(FLAGS_eop); !path.empty()) {
    ASSIGN_OR_RETURN(table, LoadEopTable(path));
    options.eop_table = &*table;
  }
  const std::string in_path = absl::GetFlag(FLAGS_in);
  if (in_path.empty()) return absl::InvalidArgumentError("--in is required");
  std::ifstream in(in_path);
  if (!in) return absl::NotFoundError(absl::StrFormat("%s: cannot open", in_path));

  const std::string out_path = absl::GetFlag(FLAGS_out);
  std::ofstream file;
  std::ostream* out = &std::cout;
  if (!out_path.empty() && out_path != "-") {
    file.open(out_path);
    if (!file) return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", out_path));
    out = &file;
  }
  return RunConvert(options, in, in_path, *out, warnings);
}

int Main(int argc, char** argv) {
  absl::SetProgramUsageMessage(kUsage);
  std::vector<std::string> normalized = NormalizeFlagSpelling(argc, argv);
  std::vector<char*> args;
  for (std::string& a : normalized) args.push_back(a.data());
  const std::vector<char*> positional = absl::ParseCommandLine(static_cast<int>(args.size()), args.data());
  if (positional.size() < 2) {
    std::fprintf(stderr, "starref: no command given\n%s\n", kUsage);
    return 2;
  }
  const std::string command = positional[1];
  Warnings warnings;
  absl::Status status;
  if (command == "convert") {
    status = Convert(&warnings);
  } else {
    std::fprintf(stderr, "starref: unknown command \"%s\"\n%s\n", command.c_str(), kUsage);
    return 2;
  }
  for (const std::string& w : warnings.list()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (!status.ok()) {
    std::fprintf(stderr, "starref %s: %s\n", command.c_str(), std::string(status.message()).c_str());
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) { return starref::Main(argc, argv); }
