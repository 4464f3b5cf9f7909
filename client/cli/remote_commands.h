// remote_commands.h — the commands that talk to a starref server (design §9): submit, stream,
// sessions, summary, errors. Each prints JSON lines on stdout; failures return a status whose
// message names the file, line, column, field or server status at fault.
#ifndef STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_
#define STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_

#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/time/time.h"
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
  bool print_estimates = false;
  std::string session_id;    // resume this session instead of creating one
  ClientOptions connection;  // TLS, token and retry window (--retry-for)
  QuaternionNormRule quaternion_norm;
};

// Creates a session (or resumes `session_id`), streams both files into it, finalises it, prints
// the summary JSON. With a retry window, outages of the server or the link are ridden through:
// each retry is told on stderr.
// Returns the summary (its verdict sets the exit status).
absl::StatusOr<v1::AssessmentSummary> SubmitOrStream(const RemoteFlight& flight);

// convert --server: a converter for RunConvert that sends rows to the server's ConvertReference,
// with the Earth orientation of `eop` (the table's rows covering each chunk travel with it).
RemoteConverterFn MakeRemoteConverter(std::shared_ptr<StarrefClient> client, TimeScale scale, FrameModel model,
                                      const EopChoice* eop);

absl::Status SessionsCommand(const std::string& server, const ClientOptions& connection, const std::string& action,
                             const std::string& id);
// Prints the server's grpc.health.v1 status; an error unless it is SERVING (container and
// orchestrator probes run it).
absl::Status HealthCommand(const std::string& server, const ClientOptions& connection, const std::string& service);
absl::StatusOr<v1::AssessmentSummary> SummaryCommand(const std::string& server, const ClientOptions& connection,
                                                     const std::string& id);
absl::Status ErrorsCommand(const std::string& server, const ClientOptions& connection, const std::string& id,
                           const std::string& out_path);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_REMOTE_COMMANDS_H_
