#include "client/cli/remote_commands.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include "absl/flags/reflection.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/batch_reader.h"
#include "client/cli/commands.h"
#include "client/cli/estimate_command.h"
#include "client/starref_client.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/time_scale_header.h"
#include "google/protobuf/wrappers.pb.h"
#include "proto/translation.h"

namespace starref {
namespace {

absl::Status Remote(absl::string_view what, const absl::Status& s) {
  if (s.ok()) return s;
  return absl::Status(s.code(), absl::StrFormat("%s: %s (%s)", what, s.message(), absl::StatusCodeToString(s.code())));
}

// A JSON string literal, escaped by protobuf's printer (a wrapped string prints as one).
std::string JsonString(const std::string& text) {
  google::protobuf::StringValue value;
  value.set_value(text);
  return MessageJson(value);
}

// A session as one JSON line: the listing's columns, without the configuration's details.
std::string SessionLine(const v1::Session& s) {
  return absl::StrCat(
      "{\"session_id\":", JsonString(s.session_id()), ",\"flight_id\":", JsonString(s.config().flight_id()),
      ",\"state\":\"", v1::SessionState_Name(s.state()), "\",\"created_utc\":", JsonString(s.config().created_utc()),
      ",\"first_epoch_utc\":", JsonString(s.first_epoch_utc()), ",\"last_epoch_utc\":", JsonString(s.last_epoch_utc()),
      ",\"epochs\":", MessageJson(s.epochs()), ",\"ihdst_samples\":", s.ihdst_samples(),
      ",\"ins_samples\":", s.ins_samples(), ",\"verdict\":\"", v1::Verdict_Name(s.verdict()), "\",\"observability\":\"",
      v1::Observability_Name(s.observability()), "\"}");
}

}  // namespace

namespace {

std::atomic<bool> interrupted{false};

// The first SIGINT or SIGTERM asks the stream to stop after its acknowledged batches; the
// handler then steps aside, so that a second one ends the program at once.
void OnInterrupt(int signal_number) {
  interrupted.store(true);
  std::signal(signal_number, SIG_DFL);
}

// An argument as a shell reads it back.
std::string ShellQuoted(const std::string& arg) {
  if (!arg.empty() &&
      arg.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_=.,:/+@%") ==
          std::string::npos) {
    return arg;
  }
  std::string quoted = "'";
  for (char c : arg) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

// The flag `arg` names in the underscore spelling ("--token-file=x" → "token_file"), or "" for a
// value ("-0.4" and "-78,-60,3000" are values: no flag starts with a digit).
std::string FlagName(const std::string& arg) {
  if (arg.size() < 2 || arg[0] != '-') return "";
  std::string name = arg.substr(arg[1] == '-' ? 2 : 1);
  name = name.substr(0, name.find('='));
  if (name.empty() || !std::isalpha(static_cast<unsigned char>(name[0]))) return "";
  std::replace(name.begin(), name.end(), '-', '_');
  return name;
}

// The commands that take up a stopped session: the same stream with --session, and finalize
// and delete with the connection options as given.
std::string ResumeAdvice(const RemoteFlight& f, const std::string& id, bool stream) {
  std::string resume = "starref", connection;
  bool has_session = false;
  const std::vector<std::string>& args = f.command_line;
  for (size_t i = 1; i < args.size(); ++i) {
    const std::string name = FlagName(args[i]);
    // The next argument is this flag's value unless it was joined ("--rate=10") or the flag is a
    // boolean (which takes none), as the flag parser itself reads them.
    const absl::CommandLineFlag* flag = name.empty() ? nullptr : absl::FindCommandLineFlag(name);
    const bool takes_value =
        flag != nullptr && !flag->IsOfType<bool>() && args[i].find('=') == std::string::npos && i + 1 < args.size();
    if (name == "session") has_session = true;
    absl::StrAppend(&resume, " ", ShellQuoted(args[i]));
    if (takes_value) absl::StrAppend(&resume, " ", ShellQuoted(args[i + 1]));
    const std::vector<absl::string_view>& connection_flags = ConnectionFlags();
    if (std::find(connection_flags.begin(), connection_flags.end(), name) != connection_flags.end()) {
      absl::StrAppend(&connection, " ", ShellQuoted(args[i]));
      if (takes_value) absl::StrAppend(&connection, " ", ShellQuoted(args[i + 1]));
    }
    if (takes_value) ++i;
  }
  if (!has_session) absl::StrAppend(&resume, " --session ", id);
  std::string text;
  if (stream) absl::StrAppend(&text, "  resume:   ", resume, "\n");
  absl::StrAppend(&text, "  finalize: starref finalize --session ", id, connection, "\n");
  absl::StrAppend(&text, "  delete:   starref sessions delete ", id, connection, "\n");
  return text;
}

// Progress on a terminal: the flight time sent, its share, the pace and the time left.
class Progress {
 public:
  Progress(std::pair<TaiTime, TaiTime> span) : span_(span), start_(std::chrono::steady_clock::now()) {}

  void Show(TaiTime reached, bool force = false) {
    const auto now = std::chrono::steady_clock::now();
    reached_ = reached;
    if (!force && now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    const double total_s = std::max(1e-9, span_.second.SecondsSince(span_.first));
    const double done_s = std::clamp(reached.SecondsSince(span_.first), 0.0, total_s);
    const double wall_s = std::chrono::duration<double>(now - start_).count();
    const double pace = wall_s > 0 ? done_s / wall_s : 0;
    const std::string left = pace > 0 ? absl::StrFormat("%s left", Clock((total_s - done_s) / pace)) : "";
    std::fprintf(stderr, "\r\033[Kflight %s of %s (%.0f%%), %.1f× real time, %s", Clock(done_s).c_str(),
                 Clock(total_s).c_str(), 100 * done_s / total_s, pace, left.c_str());
    std::fflush(stderr);
  }
  void Clear() { std::fprintf(stderr, "\r\033[K"); }
  // After a line on the same terminal: the progress again below it.
  void Redraw() {
    if (reached_) Show(*reached_, true);
  }

 private:
  static std::string Clock(double s) {
    const int64_t whole = static_cast<int64_t>(std::llround(std::max(0.0, s)));
    return absl::StrFormat("%d:%02d:%02d", whole / 3600, whole / 60 % 60, whole % 60);
  }
  std::pair<TaiTime, TaiTime> span_;
  std::chrono::steady_clock::time_point start_, last_;
  std::optional<TaiTime> reached_;
};

}  // namespace

RemoteOutcome SubmitOrStream(const RemoteFlight& f) {
  RemoteOutcome outcome;
  const char* command = f.stream ? "stream" : "submit";
  v1::SessionConfig config = f.config;
  std::optional<std::pair<TaiTime, TaiTime>> span;
  if (f.eop.table || isatty(STDERR_FILENO)) {
    absl::StatusOr<std::pair<TaiTime, TaiTime>> read = TimeSpan(f.ihdst, f.scale);
    if (!read.ok()) return {.summary = read.status()};
    span = *read;
  }
  if (f.eop.table) {
    // The rows covering the flight travel with the session, so it carries its own data.
    const TaiTime day{kNanosPerDay};
    EarthOrientationToProto(f.eop.table->RowsCovering({span->first.ns - day.ns}, {span->second.ns + day.ns}),
                            f.eop.constants, config.mutable_earth_orientation());
  } else {
    EarthOrientationToProto({}, f.eop.constants, config.mutable_earth_orientation());
  }
  config.mutable_earth_orientation()->set_error_outside_table(f.eop.outside == EopOutsidePolicy::kError);
  const size_t batch_samples = f.batch_samples != 0 ? f.batch_samples : (f.stream ? 250 : 2000);
  absl::StatusOr<InputConventions> conventions = InputConventionsFromProto(config.input_conventions());
  if (!conventions.ok()) return {.summary = conventions.status()};
  absl::StatusOr<std::unique_ptr<BatchReader>> reader = BatchReader::Open(
      f.ihdst, f.ins, f.scale, f.ins_scale, batch_samples, f.stream ? 1.0 : 1e9, f.quaternion_norm, *conventions);
  if (!reader.ok()) return {.summary = reader.status()};
  ClientOptions options = f.connection;
  std::optional<Progress> progress;
  if (span && isatty(STDERR_FILENO)) progress.emplace(*span);
  options.on_retry = [&](absl::string_view call, const absl::Status& failure, absl::Duration wait) {
    if (progress) progress->Clear();
    std::fprintf(stderr, "starref: %s: %s (%s); retrying in %.1f s\n", std::string(call).c_str(),
                 std::string(failure.message()).c_str(), absl::StatusCodeToString(failure.code()).c_str(),
                 absl::ToDoubleSeconds(wait));
  };
  StarrefClient client(f.server, options);
  const bool created = f.session_id.empty();
  absl::StatusOr<v1::Session> session = created ? client.CreateSession(config) : client.GetSession(f.session_id);
  if (!session.ok()) {
    return {.summary =
                Remote(absl::StrCat(created ? "CreateSession on " : "GetSession on ", f.server), session.status())};
  }
  const std::string id = session->session_id();

  Warnings warnings;
  std::optional<TaiTime> first;
  const auto wall_start = std::chrono::steady_clock::now();
  std::mutex print_mu;
  // A bad row or a signal ends the input here, so that the stream closes cleanly with every batch
  // sent acknowledged; the row's error is reported after.
  absl::Status source_error;
  interrupted.store(false);
  const auto previous_int = std::signal(SIGINT, OnInterrupt);
  const auto previous_term = std::signal(SIGTERM, OnInterrupt);
  absl::Status streamed = client.StreamBatches(
      id,
      [&]() -> absl::StatusOr<std::optional<v1::SampleBatch>> {
        if (interrupted.load()) return std::optional<v1::SampleBatch>();
        absl::StatusOr<std::optional<v1::SampleBatch>> batch = (*reader)->Next(&warnings);
        if (!batch.ok()) {
          source_error = batch.status();
          return std::optional<v1::SampleBatch>();
        }
        if (*batch) {
          if (!first) first = (*reader)->batch_start();
          if (f.rate > 0) {
            const double flight_s = (*reader)->batch_start().SecondsSince(*first);
            std::this_thread::sleep_until(wall_start + std::chrono::duration<double>(flight_s / f.rate));
          }
          if (progress) {
            std::lock_guard<std::mutex> lock(print_mu);
            progress->Show((*reader)->batch_start());
          }
        }
        return batch;
      },
      [&](const v1::RunningEstimate& e) {
        if (!f.stream) return;
        std::lock_guard<std::mutex> lock(print_mu);
        const bool shared_terminal = progress && isatty(STDOUT_FILENO);
        if (shared_terminal) progress->Clear();
        const std::string line = f.format == OutputFormat::kText ? RunningEstimateLine(e) : MessageJson(e) + "\n";
        std::fputs(line.c_str(), stdout);
        std::fflush(stdout);
        if (shared_terminal) progress->Redraw();
      });
  std::signal(SIGINT, previous_int);
  std::signal(SIGTERM, previous_term);
  if (progress) progress->Clear();
  for (const std::string& w : warnings.list()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  outcome.interrupted = interrupted.load();
  absl::Status failure =
      !source_error.ok() ? source_error
      : !streamed.ok()   ? Remote(absl::StrCat("StreamSamples to session ", id), streamed)
      : outcome.interrupted
          ? absl::CancelledError(absl::StrFormat("interrupted; session %s keeps the batches sent", id))
          : absl::OkStatus();
  if (failure.ok()) {
    outcome.summary = client.FinalizeSession(id);
    if (outcome.summary.ok()) return outcome;
    failure = Remote(absl::StrCat("FinalizeSession ", id), outcome.summary.status());
  }
  outcome.summary = failure;
  if (!f.stream && created) {
    // A submit is whole or nothing: the session it made is not left behind half fed.
    const absl::Status deleted = client.DeleteSession(id);
    if (deleted.ok()) {
      std::fprintf(stderr, "starref submit: deleted session %s, which this submit had created\n", id.c_str());
    } else {
      std::fprintf(stderr, "starref submit: could not delete session %s, which this submit had created (%s):\n%s",
                   id.c_str(), std::string(deleted.message()).c_str(), ResumeAdvice(f, id, false).c_str());
    }
    return outcome;
  }
  // What the session holds now, if the server can say.
  std::string held;
  if (absl::StatusOr<v1::Session> now = client.GetSession(id); now.ok()) {
    held = absl::StrFormat(" (%d IHDST and %d INS samples, %d paired epochs%s)", now->ihdst_samples(),
                           now->ins_samples(), now->epochs().paired(),
                           now->last_epoch_utc().empty() ? "" : ", up to " + now->last_epoch_utc());
  }
  std::fprintf(stderr, "starref %s: stopped; session %s is kept%s. To take it up:\n%s", command, id.c_str(),
               held.c_str(), ResumeAdvice(f, id, f.stream).c_str());
  return outcome;
}

RemoteConverterFn MakeRemoteConverter(std::shared_ptr<StarrefClient> client, TimeScale scale, FrameModel model,
                                      const EopChoice* eop) {
  return [client, scale, model, eop](size_t n,
                                     const std::function<RemoteRow(size_t)>& row) -> absl::StatusOr<RemoteConversion> {
    v1::ConvertReferenceRequest req;
    req.set_time_scale(TimeScaleToProto(scale));
    req.set_frame_model(FrameModelToProto(model));
    bool with_q = false;
    std::optional<TaiTime> first, last;
    for (size_t i = 0; i < n; ++i) {
      const RemoteRow r = row(i);
      req.add_time_ns(r.time_ns);
      req.add_lat_deg(r.lat_deg);
      req.add_lon_deg(r.lon_deg);
      req.add_alt_m(r.alt_m);
      if (i == 0) with_q = r.q_is.has_value();
      if (with_q) {
        req.add_q_is_w(r.q_is->w());
        req.add_q_is_x(r.q_is->x());
        req.add_q_is_y(r.q_is->y());
        req.add_q_is_z(r.q_is->z());
      }
      absl::StatusOr<TaiTime> t = ToTai(scale, r.time_ns, nullptr);
      if (t.ok()) {
        if (!first || *t < *first) first = *t;
        if (!last || *t > *last) last = *t;
      }
    }
    std::vector<EopRow> rows;
    if (eop->table && first) rows = eop->table->RowsCovering({first->ns - kNanosPerDay}, {last->ns + kNanosPerDay});
    EarthOrientationToProto(rows, eop->constants, req.mutable_earth_orientation());
    req.mutable_earth_orientation()->set_error_outside_table(eop->outside == EopOutsidePolicy::kError);
    absl::StatusOr<v1::ConvertReferenceResponse> resp = client->ConvertReference(req);
    RETURN_IF_ERROR(Remote("ConvertReference", resp.status()));
    RemoteConversion out;
    for (int i = 0; i < resp->q_ni_w_size(); ++i) {
      out.q_ni.emplace_back(resp->q_ni_w(i), resp->q_ni_x(i), resp->q_ni_y(i), resp->q_ni_z(i));
    }
    for (int i = 0; i < resp->q_ns_w_size(); ++i) {
      out.q_ns.emplace_back(resp->q_ns_w(i), resp->q_ns_x(i), resp->q_ns_y(i), resp->q_ns_z(i));
    }
    out.warnings.assign(resp->warnings().begin(), resp->warnings().end());
    if (out.q_ni.size() != n || (with_q && out.q_ns.size() != n)) {
      return absl::DataLossError("ConvertReference answered with the wrong number of rows");
    }
    return out;
  };
}

absl::Status SessionsCommand(const std::string& server, const ClientOptions& connection, const std::string& action,
                             const std::string& id, OutputFormat format) {
  StarrefClient client(server, connection);
  std::vector<v1::Session> shown;
  if (action == "list") {
    std::string token;
    do {
      absl::StatusOr<v1::ListSessionsResponse> page = client.ListSessions(token, 100);
      RETURN_IF_ERROR(Remote("ListSessions", page.status()));
      shown.insert(shown.end(), page->sessions().begin(), page->sessions().end());
      token = page->next_page_token();
    } while (!token.empty());
  } else if (action == "get" || action == "delete") {
    if (id.empty()) return absl::InvalidArgumentError(absl::StrFormat("sessions %s needs a session id", action));
    absl::StatusOr<v1::Session> s = client.GetSession(id);
    RETURN_IF_ERROR(Remote("GetSession", s.status()));
    if (action == "delete") RETURN_IF_ERROR(Remote("DeleteSession", client.DeleteSession(id)));
    shown.push_back(*s);
  } else {
    return absl::InvalidArgumentError(absl::StrFormat("sessions \"%s\"; must be list, get ID or delete ID", action));
  }
  if (format == OutputFormat::kText) {
    std::fputs(SessionsText(shown).c_str(), stdout);
  } else {
    for (const v1::Session& s : shown) std::printf("%s\n", SessionLine(s).c_str());
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::AssessmentSummary> SummaryCommand(const std::string& server, const ClientOptions& connection,
                                                     const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  StarrefClient client(server, connection);
  absl::StatusOr<v1::AssessmentSummary> summary = client.GetSummary(id);
  RETURN_IF_ERROR(Remote("GetSummary", summary.status()));
  return summary;
}

absl::StatusOr<v1::AssessmentSummary> FinalizeCommand(const std::string& server, const ClientOptions& connection,
                                                      const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  StarrefClient client(server, connection);
  absl::StatusOr<v1::AssessmentSummary> summary = client.FinalizeSession(id);
  RETURN_IF_ERROR(Remote(absl::StrCat("FinalizeSession ", id), summary.status()));
  return summary;
}

absl::StatusOr<v1::RunningEstimate> WatchCommand(const std::string& server, const ClientOptions& connection,
                                                 const std::string& id, OutputFormat format) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  StarrefClient client(server, connection);
  const bool redraw = format == OutputFormat::kText && isatty(STDOUT_FILENO);
  std::optional<v1::RunningEstimate> last;
  const absl::Status watched = client.WatchSession(id, [&](const v1::RunningEstimate& e) {
    last = e;
    if (format == OutputFormat::kJson) {
      std::printf("%s\n", MessageJson(e).c_str());
    } else {
      // On a terminal the table is redrawn in place; into a file or a pipe, one after another.
      std::printf("%s%s%s", redraw ? "\033[H\033[2J" : "", RunningEstimateText(e).c_str(), redraw ? "" : "\n");
    }
    std::fflush(stdout);
  });
  if (absl::IsNotFound(watched) && last) {
    return absl::NotFoundError(absl::StrFormat("session %s was deleted while watched", id));
  }
  RETURN_IF_ERROR(Remote(absl::StrCat("WatchSession ", id), watched));
  if (!last || !last->final()) {
    return absl::UnavailableError(absl::StrFormat("the watch of session %s ended without a final estimate", id));
  }
  return *last;
}

absl::Status ErrorsCommand(const std::string& server, const ClientOptions& connection, const std::string& id,
                           const std::string& out_path) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  StarrefClient client(server, connection);
  absl::StatusOr<v1::Session> session = client.GetSession(id);
  RETURN_IF_ERROR(Remote("GetSession", session.status()));
  ASSIGN_OR_RETURN(const TimeScale scale, TimeScaleFromProto(session->config().time_scale(), "time_scale"));
  const bool to_stdout = out_path.empty() || out_path == "-";
  std::ofstream file;
  if (!to_stdout) {
    file.open(out_path);
    if (!file) return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", out_path));
  }
  std::ostream& out = to_stdout ? std::cout : file;
  out << CsvPreamble(scale) << '\n' << kAttitudeErrorCsvHeader << '\n';
  absl::Status page_status;
  RETURN_IF_ERROR(Remote("ListAttitudeErrors", client.ListAttitudeErrors(id, [&](const v1::AttitudeErrorColumns& c) {
    for (int i = 0; i < c.time_ns_size(); ++i) {
      EpochError e;
      absl::StatusOr<TaiTime> t = ToTai(scale, c.time_ns(i), nullptr);
      e.t_ns = t.ok() ? t->ns : c.time_ns(i);
      e.before = {c.before_roll_deg(i) * kDegToRad, c.before_pitch_deg(i) * kDegToRad, c.before_yaw_deg(i) * kDegToRad};
      e.after = {c.after_roll_deg(i) * kDegToRad, c.after_pitch_deg(i) * kDegToRad, c.after_yaw_deg(i) * kDegToRad};
      e.rotation_before = Eigen::Vector3d(c.before_rx_deg(i), c.before_ry_deg(i), c.before_rz_deg(i)) * kDegToRad;
      e.rotation_after = Eigen::Vector3d(c.after_rx_deg(i), c.after_ry_deg(i), c.after_rz_deg(i)) * kDegToRad;
      e.outlier = c.outlier(i);
      out << AttitudeErrorCsvRow(e, scale) << '\n';
    }
  })));
  out.flush();
  if (!out) return absl::DataLossError(absl::StrFormat("%s: write failed", to_stdout ? "stdout" : out_path));
  return absl::OkStatus();
}

absl::Status HealthCommand(const std::string& server, const ClientOptions& connection, const std::string& service) {
  StarrefClient client(server, connection);
  absl::StatusOr<std::string> status = client.CheckHealth(service);
  if (!status.ok()) return Remote("Check", status.status());
  std::printf("%s\n", status->c_str());
  if (*status != "SERVING") {
    return absl::UnavailableError(absl::StrFormat("%s%s is %s", server, service.empty() ? "" : " " + service, *status));
  }
  return absl::OkStatus();
}

}  // namespace starref
