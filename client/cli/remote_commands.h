// remote_commands.h — the commands that talk to a starref server (design §9): submit, stream,
// watch, finalize, sessions, summary, errors, health. Each prints JSON lines (or, with
// --format text, tables) on stdout; failures return a status whose message names the file, line,
// column, field or server status at fault.
#ifndef STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_
#define STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "client/cli/assessment_text.h"
#include "client/cli/cli_options.h"
#include "client/cli/convert_command.h"
#include "client/starref_client.h"
#include "starref/v1/starref.pb.h"

namespace starref {

struct RemoteFlight {
  std::string server;
  std::string ihdst, ins;
  std::string flight_id;
  TimeScale scale = TimeScale::kGps;  // the IHDST file's, and the session's
  TimeScale ins_scale = TimeScale::kGps;
  v1::SessionConfig config;  // without Earth orientation
  EopChoice eop;             // --eop rows covering the flight are sent with the session
  double rate = 0;           // × real time; 0: as fast as possible
  size_t batch_samples = 0;  // 0: 2000 for submit, 250 for stream
  bool stream = false;       // stream: running estimates printed, a stop leaves the session to resume
  OutputFormat format = OutputFormat::kJson;
  std::string session_id;    // resume this session instead of creating one
  ClientOptions connection;  // TLS, token and retry window (--retry-for)
  QuaternionNormRule quaternion_norm;
  std::vector<std::string> command_line;  // as typed: the resume command is made from it
};

// The exit status of a stream stopped by SIGINT or SIGTERM (128 + SIGINT, as shells report it).
inline constexpr int kExitInterrupted = 130;

// What became of a submit or a stream: the summary, or why there is none.
struct RemoteOutcome {
  absl::StatusOr<v1::AssessmentSummary> summary = absl::UnknownError("not run");
  bool interrupted = false;  // stopped by a signal after the acknowledged batches were kept
};

// Creates a session (or resumes `session_id`), streams both files into it and finalises it; the
// caller prints the summary. With a retry window, outages of the server or the link are ridden
// through: each retry is told on stderr. With a terminal on stderr, progress is shown there.
// A submit that fails before its session is finalised deletes the session it created, and says
// so. A stream that stops (a signal, a bad row, the server gone past the retry window) first
// lets the batches sent be acknowledged, then prints the session and the commands to resume,
// finalise or delete it.
RemoteOutcome SubmitOrStream(const RemoteFlight& flight);

// convert --server: a converter for RunConvert that sends rows to the server's ConvertReference,
// with the Earth orientation of `eop` (the table's rows covering each chunk travel with it).
RemoteConverterFn MakeRemoteConverter(std::shared_ptr<StarrefClient> client, TimeScale scale, FrameModel model,
                                      const EopChoice* eop);

absl::Status SessionsCommand(const std::string& server, const ClientOptions& connection, const std::string& action,
                             const std::string& id, OutputFormat format);
// Prints the server's grpc.health.v1 status; an error unless it is SERVING (container and
// orchestrator probes run it).
absl::Status HealthCommand(const std::string& server, const ClientOptions& connection, const std::string& service);
absl::StatusOr<v1::AssessmentSummary> SummaryCommand(const std::string& server, const ClientOptions& connection,
                                                     const std::string& id);
// Ends the session's ingest and returns its summary (a finalised session's again).
absl::StatusOr<v1::AssessmentSummary> FinalizeCommand(const std::string& server, const ClientOptions& connection,
                                                      const std::string& id);
// Prints each running estimate of the session (a JSON line, or with text a table redrawn on a
// terminal) until it is finalised: returns the final estimate. A deleted session is NOT_FOUND.
absl::StatusOr<v1::RunningEstimate> WatchCommand(const std::string& server, const ClientOptions& connection,
                                                 const std::string& id, OutputFormat format);
// The per-epoch errors as CSV to `out_path`, or to stdout when it is empty or "-".
absl::Status ErrorsCommand(const std::string& server, const ClientOptions& connection, const std::string& id,
                           const std::string& out_path);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_
