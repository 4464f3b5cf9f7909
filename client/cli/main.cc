// starref — the command line (design §9): the commands of commands.h. Offline commands use the
// core directly; the others go through the client library.
//
// Flags are spelled with hyphens as in design §9 (--time-scale); Abseil's underscore spelling
// (--time_scale) is accepted too. A failure prints one line naming the file, line, column or
// field at fault to stderr and exits 1; bad usage exits 2.
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "client/cli/assessment_text.h"
#include "client/cli/cli_options.h"
#include "client/cli/commands.h"
#include "client/cli/convert_command.h"
#include "client/cli/estimate_command.h"
#include "client/cli/remote_commands.h"
#include "client/cli/report_command.h"
#include "client/cli/simulate_command.h"
#include "client/starref_client.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "core/version.h"
#include "formats/file_util.h"
#include "formats/time_scale_header.h"
#include "proto/translation.h"
#include "web/web_assets.h"

ABSL_FLAG(std::string, in, "", "input file (convert): CSV, or a CCSDS AEM of tracker attitudes with --position");
ABSL_FLAG(std::string, position, "", "convert: LAT_DEG,LON_DEG,ALT_M, the fixed site of an AEM input's attitudes");
ABSL_FLAG(std::string, reference_out, "",
          "estimate: write the reference attitude of the INS body at each paired epoch: .aem (CCSDS AEM 2.0), "
          ".csv or .json (NED)");
ABSL_FLAG(std::string, reference_frame, "",
          "estimate: REF_FRAME_A of --reference-out F.aem: ITRF, GCRF or EME2000 [ITRF]");
ABSL_FLAG(std::string, out, "",
          "convert, errors: output CSV ('-' or empty: stdout); simulate: output directory; report: the HTML file");
ABSL_FLAG(std::string, web_root, "",
          "report: the folder of starref's web pages (empty: the installed one, or the source tree's web/ for a "
          "program run from the build tree)");
ABSL_FLAG(std::string, ihdst, "", "IHDST file: CSV (time, qw, qx, qy, qz [, valid]) or a CCSDS AEM (1.0 or 2.0)");
ABSL_FLAG(std::string, ins, "", "INS CSV file: time, lat_deg, lon_deg, alt_m and Euler angles or qw..qz");
ABSL_FLAG(std::string, errors_out, "", "estimate: write the per-epoch attitude errors to this file (.csv, or .json)");
// remote commands
ABSL_FLAG(std::string, server, "", "submit, stream, sessions, summary, errors: the server's HOST:PORT");
ABSL_FLAG(std::string, flight_id, "", "submit, stream: the flight's name");
ABSL_FLAG(std::string, session, "",
          "summary, errors, watch, finalize: the session id; submit, stream: resume this session");
ABSL_FLAG(std::string, service, "", "health: the service to ask about (empty: the server as a whole)");
ABSL_FLAG(std::string, readers, "", "submit, stream: principals who may also read and watch the session, NAME,...");
ABSL_FLAG(std::string, format, "json",
          "json (one line, the summary's contract) or text (the verdict first, angles in degrees, sigma in arcsec)");
ABSL_FLAG(std::string, token_file, "", "remote commands: a file holding the bearer token");
ABSL_FLAG(std::string, ca, "", "remote commands: PEM CA of the server's certificate (with it: TLS)");
ABSL_FLAG(std::string, cert, "", "remote commands: PEM client certificate (mTLS; with --key)");
ABSL_FLAG(std::string, key, "", "remote commands: PEM private key of --cert");
ABSL_FLAG(double, call_deadline_s, 60, "remote commands: deadline of each unary call, s (FinalizeSession: 10x)");
ABSL_FLAG(double, connect_timeout_s, 20,
          "remote commands: how long one attempt to connect may take, s (a satellite link needs seconds)");
ABSL_FLAG(double, retry_for, 0,
          "submit, stream, watch: ride through server restarts and broken links, each outage up to this many seconds");
ABSL_FLAG(double, rate, 0, "stream: replay at this many times real time (0: as fast as possible)");
ABSL_FLAG(uint32_t, batch_samples, 0, "submit, stream: samples a batch (0: 2000 for submit, 250 for stream)");
// simulate
ABSL_FLAG(std::string, profile, "aircraft", "simulate: aircraft, yaw-only, constant, dither or pitch-only");
ABSL_FLAG(double, duration_s, 300, "simulate: flight duration, s");
ABSL_FLAG(double, ihdst_rate_hz, 25, "simulate: IHDST rate, Hz");
ABSL_FLAG(double, ins_rate_hz, 100, "simulate: INS rate, Hz");
ABSL_FLAG(uint64_t, seed, 1, "simulate: random seed");
ABSL_FLAG(std::string, installation_deg, "", "simulate: true X as R,P,Y degrees (default: the paper's)");
ABSL_FLAG(std::string, misalignment_deg, "", "simulate: true Y as R,P,Y degrees (default: the paper's)");
ABSL_FLAG(double, ins_time_offset_s, 0, "simulate: INS clock offset tau, s");
ABSL_FLAG(double, outlier_fraction, 0, "simulate: fraction of gross IHDST outliers");
ABSL_FLAG(double, outlier_deg, 0.3, "simulate: size of a gross IHDST outlier, deg");
ABSL_FLAG(int, paper_noise, 0,
          "simulate: the paper's noise of size factor N (IHDST 5N arcsec isotropic, INS 0.01N deg); "
          "overrides --ihdst-noise-arcsec and --ins-noise-deg");
ABSL_FLAG(bool, random_signs, true, "simulate: flip quaternion signs at random");
ABSL_FLAG(bool, ins_quaternion, false, "simulate: write the INS attitude as qw..qz instead of Euler angles");
ABSL_FLAG(std::string, start_utc, "", "simulate: when the flight starts, ISO 8601 UTC (default 2019-08-20T20:00:00Z)");
ABSL_FLAG(std::string, start_position, "",
          "simulate: where the flight starts, LAT_DEG,LON_DEG,ALT_M (default 34.2,108.9,4000)");

namespace starref {
namespace {

// The exit status of a command whose assessment is not VERDICT_OK (failures are 1, usage 2).
constexpr int kExitNotTrusted = 3;

// Abseil flag names cannot contain '-': rewrite "--time-scale=x" to "--time_scale=x".
std::vector<std::string> NormalizeFlagSpelling(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  bool after_terminator = false;
  for (size_t i = 1; i < args.size(); ++i) {
    std::string& a = args[i];
    if (a == "--") after_terminator = true;
    if (after_terminator || a.size() < 3 || a[0] != '-') continue;
    const size_t start = a[1] == '-' ? 2 : 1;
    // A value ("-0.4", "-78,-60,3000") is not a flag name.
    if (!std::isalpha(static_cast<unsigned char>(a[start]))) continue;
    const size_t end = std::min(a.find('='), a.size());
    for (size_t k = start; k < end; ++k) {
      if (a[k] == '-') a[k] = '_';
    }
  }
  return args;
}

absl::StatusOr<ClientOptions> ConnectionFromFlags();

// `starref help [COMMAND]`, `starref -h`, and `starref COMMAND --help` or `-h`: the help on stdout,
// exit 0 (2 for help on a command that does not exist). Nullopt: not a request for help.
std::optional<int> Help(const std::vector<std::string>& args, const std::string& usage) {
  const auto is_help = [](const std::string& a) { return a == "-h" || a == "--help" || a == "-help"; };
  if (args.size() < 2) return std::nullopt;
  if (args[1] == "help" || is_help(args[1])) {
    if (args[1] == "help" && args.size() > 2) {
      const CommandSpec* c = FindCommand(args[2]);
      if (c == nullptr) {
        std::fprintf(stderr, "starref help: no command \"%s\"\n%s\n", args[2].c_str(), usage.c_str());
        return 2;
      }
      std::printf("%s", CommandHelp(*c).c_str());
      return 0;
    }
    std::printf("%s\n", usage.c_str());
    return 0;
  }
  const CommandSpec* c = FindCommand(args[1]);
  if (c == nullptr) return std::nullopt;
  for (size_t i = 2; i < args.size() && args[i] != "--"; ++i) {
    if (is_help(args[i])) {
      std::printf("%s", CommandHelp(*c).c_str());
      return 0;
    }
  }
  return std::nullopt;
}

absl::Status Convert(Warnings* warnings) {
  ConvertOptions options;
  const std::string in_path = absl::GetFlag(FLAGS_in);
  if (in_path.empty()) return absl::InvalidArgumentError("--in is required");
  ASSIGN_OR_RETURN(const std::optional<TimeScale> given, GivenTimeScaleFromFlags());
  const bool aem = IsAemFile(in_path);
  if (aem) {
    ASSIGN_OR_RETURN(options.time_scale, AemFileTimeScale(in_path, std::nullopt, "--time-scale"));
  } else {
    ASSIGN_OR_RETURN(options.time_scale, FileTimeScale(in_path, given, "--time-scale"));
  }
  if (const std::string where = absl::GetFlag(FLAGS_position); !where.empty()) {
    ASSIGN_OR_RETURN(const std::vector<double> p, NumberList(where, 3, "position"));
    RETURN_IF_ERROR(GeodeticFromDegrees(p[0], p[1], p[2], "--position").status());
    options.position = FixedPosition{p[0], p[1], p[2]};
  }
  ASSIGN_OR_RETURN(options.frame_model, FrameModelFromFlags());
  ASSIGN_OR_RETURN(options.aberration, AberrationFromFlags());
  ASSIGN_OR_RETURN(options.quaternion_norm, QuaternionNormRuleFromFlags());
  ASSIGN_OR_RETURN(options.conventions, InputConventionsFromFlags());
  ASSIGN_OR_RETURN(const EopChoice eop, EopFromFlags());
  options.eop_table = eop.table ? &*eop.table : nullptr;
  options.eop_constants = eop.constants;
  options.eop_outside = eop.outside;
  if (const std::string server = absl::GetFlag(FLAGS_server); !server.empty()) {
    ASSIGN_OR_RETURN(const ClientOptions connection, ConnectionFromFlags());
    options.remote = MakeRemoteConverter(std::make_shared<StarrefClient>(server, connection), options.time_scale,
                                         options.frame_model, &eop);
  }
  RETURN_IF_ERROR(CheckReadableFile(in_path));
  std::ifstream in(in_path);
  if (!in) return absl::UnavailableError(absl::StrFormat("%s: cannot open", in_path));
  const std::string out_path = absl::GetFlag(FLAGS_out);
  const auto run = [&](std::ostream& out) {
    return aem ? RunConvertAem(options, in_path, out, warnings) : RunConvert(options, in, in_path, out, warnings);
  };
  if (out_path.empty() || out_path == "-") return run(std::cout);
  ASSIGN_OR_RETURN(const std::unique_ptr<OutputFile> file, OutputFile::Open(out_path));
  RETURN_IF_ERROR(run(file->stream()));
  return file->Commit();
}

absl::StatusOr<v1::AssessmentSummary> Estimate(const std::function<void(const EpochError&)>& on_error = {},
                                               InputCounts* counts = nullptr) {
  EstimateFiles files{absl::GetFlag(FLAGS_ihdst), absl::GetFlag(FLAGS_ins), absl::GetFlag(FLAGS_errors_out)};
  files.reference_out.path = absl::GetFlag(FLAGS_reference_out);
  files.reference_out.object_name = absl::GetFlag(FLAGS_flight_id);
  if (const std::string frame = absl::GetFlag(FLAGS_reference_frame); !frame.empty()) {
    ASSIGN_OR_RETURN(files.reference_out.frame, ParseReferenceFrame(frame));
    if (files.reference_out.path.empty()) {
      return absl::InvalidArgumentError("--reference-frame sets the frame of --reference-out F.aem; give that too");
    }
  }
  if (files.ihdst.empty()) return absl::InvalidArgumentError("--ihdst is required");
  if (files.ins.empty()) return absl::InvalidArgumentError("--ins is required");
  ASSIGN_OR_RETURN(const FileTimeScales scales, FileTimeScalesFromFlags(files.ihdst, files.ins));
  files.ihdst_scale = scales.ihdst;
  files.ins_scale = scales.ins;
  ASSIGN_OR_RETURN(files.quaternion_norm, QuaternionNormRuleFromFlags());
  ASSIGN_OR_RETURN(AssessmentOptions options, AssessmentOptionsFromFlags());
  options.time_scale = scales.ihdst;
  options.ins_time_scale = scales.ins;
  ASSIGN_OR_RETURN(const EopChoice eop, EopFromFlags());
  ASSIGN_OR_RETURN(AssessmentResult result, RunEstimate(files, options, eop, on_error, counts));
  // A simulated flight records the Earth orientation its world had: another one here moves Y
  // (and X) away from truth.json by the difference, which no check can see.
  for (const std::string& path : {files.ihdst, files.ins}) {
    const std::optional<DeclaredLine> simulated = DeclaredValue(path, "earth_orientation");
    if (!simulated || simulated->value == eop.Identity()) continue;
    result.warnings.Add(absl::StrFormat(
        "%s:%d was simulated with the Earth orientation \"%s\", but this estimate uses \"%s\": its X and Y will "
        "differ from the simulation's truth by the difference (give the same %s)",
        path, simulated->line, simulated->value, eop.Identity(),
        absl::StartsWith(simulated->value, "none") ? "none: drop --eop, --dut1, --xp and --yp"
                                                   : "table with --eop, or the same constants"));
    break;
  }
  return SummaryToProto(result);
}

// The report offline: the estimate of `estimate`, with its errors and the session it would be.
absl::StatusOr<ReportData> OfflineReportData() {
  ReportData data;
  std::vector<EpochError> errors;
  InputCounts counts;
  ASSIGN_OR_RETURN(data.summary, Estimate([&](const EpochError& e) { errors.push_back(e); }, &counts));
  ASSIGN_OR_RETURN(const TimeScale scale, TimeScaleFromProto(data.summary.time_scale(), "time_scale"));
  data.errors_total = errors.size();
  v1::AttitudeErrorColumns all;
  for (const EpochError& e : KeepEvenlySpaced(std::move(errors), kReportMaxPoints)) AppendAttitudeError(e, scale, &all);
  AppendShownErrors(all, &data.errors);
  v1::Session& session = data.session;
  ASSIGN_OR_RETURN(*session.mutable_config(), SessionConfigFromFlags(absl::GetFlag(FLAGS_flight_id)));
  session.mutable_config()->set_time_scale(data.summary.time_scale());
  session.set_state(v1::SESSION_STATE_FINALIZED);
  *session.mutable_epochs() = data.summary.epochs();
  session.set_ihdst_samples(static_cast<uint32_t>(counts.ihdst));
  session.set_ins_samples(static_cast<uint32_t>(counts.ins));
  session.set_first_epoch_utc(data.summary.first_epoch_utc());
  session.set_last_epoch_utc(data.summary.last_epoch_utc());
  session.set_verdict(data.summary.verdict());
  session.set_observability(data.summary.observability());
  ASSIGN_OR_RETURN(const EopChoice eop, EopFromFlags());
  session.set_earth_orientation_source(eop.SourceText());
  session.set_server_version(kVersion);  // offline: this program computed it
  return data;
}

absl::Status Simulate() {
  SimulationConfig c = PaperExperiment(1, absl::GetFlag(FLAGS_seed));
  ASSIGN_OR_RETURN(c.profile, ParseSimProfile(absl::GetFlag(FLAGS_profile)));
  ASSIGN_OR_RETURN(const AssessmentOptions assess, AssessmentOptionsFromFlags());
  c.noise = assess.estimator.noise;
  if (const int n = absl::GetFlag(FLAGS_paper_noise); n != 0) {
    if (n < 1 || n > 100) return absl::InvalidArgumentError(absl::StrFormat("--paper-noise = %d; must be 1 to 100", n));
    c.noise = PaperExperiment(n, 0).noise;
  }
  c.frame_model = assess.frame_model;
  // What the estimate fits (auto, the flag's default) the simulator draws as none.
  if (assess.estimator.ins_error_model.kind == InsErrorModelKind::kFixed) c.ins_error = assess.estimator.ins_error_model;
  c.duration_s = absl::GetFlag(FLAGS_duration_s);
  c.ihdst_rate_hz = absl::GetFlag(FLAGS_ihdst_rate_hz);
  c.ins_rate_hz = absl::GetFlag(FLAGS_ins_rate_hz);
  c.ins_time_offset_s = absl::GetFlag(FLAGS_ins_time_offset_s);
  c.outlier_fraction = absl::GetFlag(FLAGS_outlier_fraction);
  c.outlier_deg = absl::GetFlag(FLAGS_outlier_deg);
  c.random_signs = absl::GetFlag(FLAGS_random_signs);
  if (const std::string start = absl::GetFlag(FLAGS_start_utc); !start.empty()) {
    absl::StatusOr<TaiTime> t = ParseIsoUtc(start, nullptr);
    if (!t.ok()) return absl::InvalidArgumentError(absl::StrFormat("--start-utc: %s", t.status().message()));
    c.start = *t;
  }
  if (const std::string where = absl::GetFlag(FLAGS_start_position); !where.empty()) {
    ASSIGN_OR_RETURN(const std::vector<double> p, NumberList(where, 3, "start-position"));
    ASSIGN_OR_RETURN(c.start_position, GeodeticFromDegrees(p[0], p[1], p[2], "--start-position"));
  }
  for (const auto& [flag, name, target] :
       {std::tuple{absl::GetFlag(FLAGS_installation_deg), "installation-deg", &c.installation},
        std::tuple{absl::GetFlag(FLAGS_misalignment_deg), "misalignment-deg", &c.misalignment}}) {
    if (flag.empty()) continue;
    ASSIGN_OR_RETURN(const std::vector<double> v, NumberList(flag, 3, name));
    *target = {v[0] * kDegToRad, v[1] * kDegToRad, v[2] * kDegToRad};
  }
  if (!(c.duration_s > 0 && c.duration_s <= 86400 * 2) || !(c.ihdst_rate_hz > 0 && c.ihdst_rate_hz <= 1000) ||
      !(c.ins_rate_hz > 0 && c.ins_rate_hz <= 2000) || !(c.outlier_fraction >= 0 && c.outlier_fraction < 1)) {
    return absl::InvalidArgumentError(
        "simulate: --duration-s must be in (0, 172800], --ihdst-rate-hz in (0, 1000], --ins-rate-hz in "
        "(0, 2000], --outlier-fraction in [0, 1)");
  }
  SimulateOutput output;
  output.dir = absl::GetFlag(FLAGS_out);
  if (output.dir.empty()) return absl::InvalidArgumentError("--out DIR is required");
  ASSIGN_OR_RETURN(output.time_scale, TimeScaleFromFlags());
  output.ins_quaternion = absl::GetFlag(FLAGS_ins_quaternion);
  ASSIGN_OR_RETURN(EopChoice eop, EopFromFlags());
  // No Earth orientation given: the table starref ships, so that the simulated world is the one
  // an estimate with that table sees (truth.json and the files record which).
  if (!eop.table && !eop.constants.ut1_minus_utc_s && !eop.constants.xp_arcsec && !eop.constants.yp_arcsec) {
    if (const std::string bundled = BundledEopTablePath(); std::filesystem::exists(bundled)) {
      ASSIGN_OR_RETURN(eop.table, LoadEopTable(bundled));
    }
  }
  output.earth_orientation = eop.Identity();
  return RunSimulate(c, output, eop.Provider());
}

absl::StatusOr<std::string> ServerFlag() {
  const std::string server = absl::GetFlag(FLAGS_server);
  if (server.empty()) return absl::InvalidArgumentError("--server HOST:PORT is required");
  return server;
}

// TLS and token from --ca, --cert, --key and --token-file.
absl::StatusOr<ClientOptions> ConnectionFromFlags() {
  ClientOptions options;
  const std::string ca = absl::GetFlag(FLAGS_ca), cert = absl::GetFlag(FLAGS_cert), key = absl::GetFlag(FLAGS_key);
  if (cert.empty() != key.empty()) return absl::InvalidArgumentError("--cert and --key go together");
  if (!cert.empty() && ca.empty())
    return absl::InvalidArgumentError("--cert needs --ca (a client certificate is for TLS)");
  if (!ca.empty()) {
    grpc::SslCredentialsOptions ssl;
    ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadFileToString(ca));
    if (!cert.empty()) {
      ASSIGN_OR_RETURN(ssl.pem_cert_chain, ReadFileToString(cert));
      ASSIGN_OR_RETURN(ssl.pem_private_key, ReadFileToString(key));
    }
    options.credentials = grpc::SslCredentials(ssl);
  }
  const double deadline = absl::GetFlag(FLAGS_call_deadline_s);
  if (!(deadline > 0) || !std::isfinite(deadline))
    return absl::InvalidArgumentError("--call-deadline-s must be positive");
  options.call_deadline = absl::Seconds(deadline);
  options.finalize_deadline = absl::Seconds(10 * deadline);
  const double connect_timeout = absl::GetFlag(FLAGS_connect_timeout_s);
  if (!(connect_timeout > 0) || !std::isfinite(connect_timeout))
    return absl::InvalidArgumentError("--connect-timeout-s must be positive");
  options.connect_timeout = absl::Seconds(connect_timeout);
  if (const std::string token_file = absl::GetFlag(FLAGS_token_file); !token_file.empty()) {
    ASSIGN_OR_RETURN(const std::string token, ReadFileToString(token_file));
    options.bearer_token = std::string(absl::StripAsciiWhitespace(token));
    if (options.bearer_token.empty())
      return absl::InvalidArgumentError(absl::StrFormat("--token-file %s is empty", token_file));
  }
  return options;
}

absl::StatusOr<OutputFormat> FormatFromFlags() { return ParseOutputFormat(absl::GetFlag(FLAGS_format)); }

absl::StatusOr<RemoteFlight> RemoteFlightFromFlags(bool stream, int argc, char** argv) {
  RemoteFlight f;
  f.command_line.assign(argv, argv + argc);
  ASSIGN_OR_RETURN(f.format, FormatFromFlags());
  ASSIGN_OR_RETURN(f.server, ServerFlag());
  f.ihdst = absl::GetFlag(FLAGS_ihdst);
  f.ins = absl::GetFlag(FLAGS_ins);
  if (f.ihdst.empty() || f.ins.empty()) return absl::InvalidArgumentError("--ihdst and --ins are required");
  f.flight_id = absl::GetFlag(FLAGS_flight_id);
  ASSIGN_OR_RETURN(const FileTimeScales scales, FileTimeScalesFromFlags(f.ihdst, f.ins));
  f.scale = scales.ihdst;  // the session's: the INS times are sent in it too
  f.ins_scale = scales.ins;
  ASSIGN_OR_RETURN(f.quaternion_norm, QuaternionNormRuleFromFlags());
  ASSIGN_OR_RETURN(f.config, SessionConfigFromFlags(f.flight_id));
  f.config.set_time_scale(TimeScaleToProto(f.scale));
  for (absl::string_view reader : absl::StrSplit(absl::GetFlag(FLAGS_readers), ',', absl::SkipWhitespace())) {
    f.config.add_readers(std::string(absl::StripAsciiWhitespace(reader)));
  }
  ASSIGN_OR_RETURN(f.eop, EopFromFlags());
  f.rate = stream ? absl::GetFlag(FLAGS_rate) : 0;
  if (!(f.rate >= 0) || !std::isfinite(f.rate)) return absl::InvalidArgumentError("--rate must be 0 or positive");
  f.batch_samples = absl::GetFlag(FLAGS_batch_samples);
  f.stream = stream;
  f.session_id = absl::GetFlag(FLAGS_session);
  const double retry_for = absl::GetFlag(FLAGS_retry_for);
  if (!(retry_for >= 0) || !std::isfinite(retry_for))
    return absl::InvalidArgumentError("--retry-for must be 0 or positive");
  ASSIGN_OR_RETURN(f.connection, ConnectionFromFlags());
  f.connection.retry_for = absl::Seconds(retry_for);
  return f;
}

void PrintSummary(const v1::AssessmentSummary& summary, OutputFormat format) {
  if (format == OutputFormat::kText) {
    std::fputs(SummaryText(summary).c_str(), stdout);
  } else {
    std::printf("%s\n", SummaryJson(summary).c_str());
  }
  std::fflush(stdout);
}

int Main(int argc, char** argv) {
  const std::string usage = UsageText();
  absl::SetProgramUsageMessage(usage);
  absl::SetFlagsUsageConfig({.version_string = [] { return std::string(kVersionLine) + "\n"; }});
  std::vector<std::string> normalized = NormalizeFlagSpelling(argc, argv);
  std::vector<char*> args;
  for (std::string& a : normalized) args.push_back(a.data());
  if (const std::optional<int> helped = Help(normalized, usage)) return *helped;
  if (const absl::Status table = CheckCommandTable(); !table.ok()) {
    std::fprintf(stderr, "starref: %s\n", std::string(table.message()).c_str());  // a defect of the program
    return 70;
  }
  const std::vector<char*> positional = absl::ParseCommandLine(static_cast<int>(args.size()), args.data());
  if (positional.size() < 2) {
    std::fprintf(stderr, "starref: no command given\n%s\n", usage.c_str());
    return 2;
  }
  const std::string command = positional[1];
  const CommandSpec* spec = FindCommand(command);
  if (spec == nullptr) {
    std::fprintf(stderr, "starref: unknown command \"%s\"\n%s\n", command.c_str(), usage.c_str());
    return 2;
  }
  if (const absl::Status belongs = CheckFlagsBelongTo(*spec, normalized); !belongs.ok()) {
    std::fprintf(stderr, "starref: %s (starref help %s lists its options)\n", std::string(belongs.message()).c_str(),
                 command.c_str());
    return 2;
  }
  Warnings warnings;
  absl::Status status;
  // Commands that print an assessment: its verdict sets the exit status.
  std::optional<absl::StatusOr<v1::AssessmentSummary>> assessed;
  std::optional<v1::Verdict> verdict;  // of a watch's final estimate
  bool interrupted = false;
  const absl::StatusOr<OutputFormat> format = FormatFromFlags();
  const auto remote = [&](const std::function<absl::Status(const std::string&, const ClientOptions&)>& run) {
    const absl::StatusOr<std::string> server = ServerFlag();
    const absl::StatusOr<ClientOptions> connection = ConnectionFromFlags();
    return !server.ok() ? server.status() : !connection.ok() ? connection.status() : run(*server, *connection);
  };
  if (!format.ok()) {
    status = format.status();
  } else if (command == "convert") {
    status = Convert(&warnings);
  } else if (command == "estimate") {
    assessed = Estimate();
  } else if (command == "simulate") {
    status = Simulate();
  } else if (command == "submit" || command == "stream") {
    absl::StatusOr<RemoteFlight> flight = RemoteFlightFromFlags(command == "stream", argc, argv);
    if (flight.ok()) {
      RemoteOutcome outcome = SubmitOrStream(*flight);
      interrupted = outcome.interrupted;
      assessed = std::move(outcome.summary);
    } else {
      assessed = flight.status();
    }
  } else if (command == "sessions") {
    status = remote([&](const std::string& server, const ClientOptions& connection) {
      if (positional.size() < 3) return absl::InvalidArgumentError("sessions needs list, get ID or delete ID");
      return SessionsCommand(server, connection, positional[2], positional.size() > 3 ? positional[3] : "", *format);
    });
  } else if (command == "health") {
    status = remote([&](const std::string& server, const ClientOptions& connection) {
      return HealthCommand(server, connection, absl::GetFlag(FLAGS_service));
    });
  } else if (command == "summary" || command == "finalize") {
    status = remote([&](const std::string& server, const ClientOptions& connection) {
      const std::string id = absl::GetFlag(FLAGS_session);
      assessed =
          command == "summary" ? SummaryCommand(server, connection, id) : FinalizeCommand(server, connection, id);
      return absl::OkStatus();
    });
  } else if (command == "watch") {
    status = remote([&](const std::string& server, ClientOptions connection) {
      const double retry_for = absl::GetFlag(FLAGS_retry_for);
      if (!(retry_for >= 0) || !std::isfinite(retry_for))
        return absl::InvalidArgumentError("--retry-for must be 0 or positive");
      connection.retry_for = absl::Seconds(retry_for);
      absl::StatusOr<v1::RunningEstimate> last =
          WatchCommand(server, connection, absl::GetFlag(FLAGS_session), *format);
      if (last.ok()) verdict = last->verdict();
      return last.status();
    });
  } else if (command == "report") {
    absl::StatusOr<ReportData> data =
        absl::GetFlag(FLAGS_session).empty() ? OfflineReportData() : [&]() -> absl::StatusOr<ReportData> {
      absl::StatusOr<ReportData> remote_data = absl::InternalError("not run");
      const absl::Status connected = remote([&](const std::string& server, const ClientOptions& connection) {
        remote_data = RemoteReportData(server, connection, absl::GetFlag(FLAGS_session));
        return absl::OkStatus();
      });
      return connected.ok() ? remote_data : absl::StatusOr<ReportData>(connected);
    }();
    status = data.ok() ? WriteReport(*data, WebRoot(absl::GetFlag(FLAGS_web_root)), absl::GetFlag(FLAGS_out))
                       : data.status();
    if (status.ok()) {
      std::fprintf(stderr, "starref report: wrote %s (%s, %lld epochs)\n", absl::GetFlag(FLAGS_out).c_str(),
                   v1::Verdict_Name(data->summary.verdict()).c_str(), static_cast<long long>(data->errors_total));
      if (data->summary.verdict() != v1::VERDICT_OK) verdict = data->summary.verdict();
    }
  } else if (command == "errors") {
    status = remote([&](const std::string& server, const ClientOptions& connection) {
      return ErrorsCommand(server, connection, absl::GetFlag(FLAGS_session), absl::GetFlag(FLAGS_out));
    });
  }
  if (assessed) status = assessed->status();
  if (assessed && assessed->ok()) PrintSummary(**assessed, *format);
  for (const std::string& w : warnings.list()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (assessed && assessed->ok()) {
    for (const std::string& w : (*assessed)->warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  }
  if (!status.ok()) {
    std::fprintf(stderr, "starref %s: %s\n", command.c_str(), std::string(status.message()).c_str());
    return interrupted ? kExitInterrupted : 1;
  }
  if (assessed && (*assessed)->verdict() != v1::VERDICT_OK) {
    const v1::AssessmentSummary& s = **assessed;
    std::fprintf(stderr, "starref %s: %s; the numbers above are not to be trusted as they stand:\n", command.c_str(),
                 v1::Verdict_Name(s.verdict()).c_str());
    for (const std::string& r : s.verdict_reasons()) std::fprintf(stderr, "  - %s\n", r.c_str());
    return kExitNotTrusted;
  }
  if (verdict && *verdict != v1::VERDICT_OK) {
    std::fprintf(stderr, "starref %s: the %s is %s; not to be trusted as it stands\n", command.c_str(),
                 command == "report" ? "flight's verdict" : "final estimate", v1::Verdict_Name(*verdict).c_str());
    return kExitNotTrusted;
  }
  return 0;
}

}  // namespace
}  // namespace starref

int main(int argc, char** argv) { return starref::Main(argc, argv); }
