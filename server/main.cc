// starref-server — the starref service (design §8–9).
//
//   starref-server --listen ADDR --data-dir DIR [--eop FILE] [--store sqlite|memory|postgres://…]
//                  [--replica-id NAME] [--lease-s S]
//                  [--sync full|normal] [--max-store-mb N] [--recovery-threads N]
//                  [--max-sessions N] [--max-batch-samples N] [--max-session-samples N]
//                  [--max-message-bytes N] [--default-deadline-s S] [--shutdown-grace-s S]
//
// Sessions are kept in DIR/starref.db (SQLite, WAL); a batch is acknowledged once its
// transaction is committed. At start-up every stored session is recovered before the server
// listens. Prints "starref-server listening on HOST:PORT" on stderr once it accepts calls (with
// port 0, the port chosen). SIGTERM or SIGINT: ends open sample streams and watches with
// UNAVAILABLE once what they handed over is acknowledged (clients resume elsewhere or later),
// stops accepting calls, lets running ones end within the grace period, cancels the rest,
// commits what is queued, and exits.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/status_macros.h"
#include "core/version.h"
#include "formats/file_util.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "server/access.h"
#include "server/commit_queue.h"
#include "server/flight_session.h"
#include "server/http_gateway.h"
#include "server/memory_store.h"
#include "server/metrics.h"
#include "server/postgres_store.h"
#include "server/service.h"
#include "server/session_registry.h"
#include "server/sqlite_store.h"
#include "web/web_assets.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50051", "address to listen on, HOST:PORT (port 0: any free port)");
ABSL_FLAG(std::string, data_dir, "", "directory for the server's store (created if missing)");
ABSL_FLAG(std::string, store, "sqlite",
          "sqlite (DIR/starref.db, durable), memory (sessions end with the process), or postgres://USER@HOST:PORT/DB "
          "(shared by several servers; the password from PGPASSWORD or ~/.pgpass)");
ABSL_FLAG(std::string, replica_id, "",
          "postgres: this server's name in the session leases, unique among the servers (default: HOSTNAME-PID)");
ABSL_FLAG(double, lease_s, 5,
          "postgres: a session's lease, s; a server that has not written a session for this long may lose it to "
          "another");
ABSL_FLAG(std::string, sync, "full",
          "full: fsync at every commit (an acknowledged batch survives a power cut); normal: survives a crash of "
          "the server but not of the machine, faster");
ABSL_FLAG(uint64_t, max_store_mb, 0, "largest the database may grow, MiB (0: as large as the disk allows)");
ABSL_FLAG(int32_t, recovery_threads, 2, "threads that replay stored sessions at start-up");
ABSL_FLAG(std::string, eop, "", "IERS Earth orientation file (14 C04 or finals2000A) for sessions without their own");
ABSL_FLAG(uint32_t, max_sessions, 1000, "most sessions held at once");
ABSL_FLAG(uint64_t, max_session_samples, starref::FlightSession::kDefaultMaxSamples,
          "most samples a session holds (IHDST and INS; about 60 bytes each in the store)");
ABSL_FLAG(uint32_t, max_batch_samples, 100000, "most samples of one kind in a batch");
ABSL_FLAG(uint32_t, max_message_bytes, 64 << 20, "largest message received, bytes");
ABSL_FLAG(double, shutdown_grace_s, 5.0, "on SIGTERM/SIGINT, how long running calls may take to end");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain of the server (with --tls-key: TLS)");
ABSL_FLAG(std::string, tls_key, "", "PEM private key of the server");
ABSL_FLAG(std::string, client_ca, "", "PEM CA: clients must present a certificate it signed (mTLS)");
ABSL_FLAG(std::string, tokens, "",
          "bearer tokens: PRINCIPAL ROLE SHA256HEX a line (re-read on SIGHUP); without it the server is open "
          "(loopback only)");
ABSL_FLAG(uint32_t, max_sessions_per_principal, 0, "most sessions one principal may hold (0: only --max-sessions)");
ABSL_FLAG(uint32_t, max_streams_per_principal, 64, "most sample streams one principal may have open at once (0: any)");
ABSL_FLAG(uint32_t, max_watches_per_principal, 64, "most WatchSession calls one principal may have open (0: any)");
ABSL_FLAG(double, max_connection_idle_s, 1800, "a connection without calls this long is closed (0: never)");
ABSL_FLAG(double, max_samples_per_second, 0,
          "most samples a second one principal may send, over all its streams (0: no limit); past it a batch is "
          "RESOURCE_EXHAUSTED with the time to wait");
ABSL_FLAG(double, default_deadline_s, 300,
          "deadline of the calls that end by themselves (all but StreamSamples and WatchSession) when the client "
          "gives none or a later one (0: none)");
ABSL_FLAG(bool, insecure, false, "allow plaintext on a listen address that is not loopback");
ABSL_FLAG(std::string, http_listen, "",
          "the HTTP/JSON face, HOST:PORT (empty: none; port 0: any free port); TLS and tokens as for --listen");
ABSL_FLAG(uint32_t, http_max_body_mb, 64,
          "largest HTTP request body, MiB, however framed (413 past it: before it is read when its length is "
          "declared, as it arrives when chunked)");
ABSL_FLAG(uint32_t, http_max_header_kb, 64, "largest HTTP request head (request line and fields), KiB (431 past it)");
ABSL_FLAG(uint32_t, http_max_connections, 1024, "HTTP connections open at once (one past it is closed)");
ABSL_FLAG(std::string, http_allowed_hosts, "",
          "Host header values the HTTP face answers, HOST:PORT comma-separated (empty: the listen address, "
          "localhost, 127.0.0.1 and [::1] with its port; checked always without --tokens, with them when given)");
ABSL_FLAG(std::string, http_trusted_proxies, "",
          "addresses of proxies whose X-Forwarded-For names the client (for the authentication throttle and the "
          "audit log), comma-separated; others' is ignored");
ABSL_FLAG(std::string, http_allowed_origins, "",
          "origins (scheme://host:port) whose pages may call the HTTP API besides the server's own, comma-separated; "
          "a request from any other Origin is refused (403)");
ABSL_FLAG(std::string, http_cors_origin, "",
          "origins that may call the HTTP API from a browser, comma-separated, or * (empty: no CORS headers)");
ABSL_FLAG(uint32_t, http_threads, 0, "threads for HTTP requests other than watches (0: max(8, cores - 1))");
ABSL_FLAG(uint32_t, http_max_watchers, 64,
          "server-sent-event watchers at once, each holding a thread of its own (past it: 503)");
ABSL_FLAG(int32_t, http_heartbeat_s, 15, "a server-sent-event watch with nothing to send sends a comment this often");
ABSL_FLAG(std::string, web_root, "",
          "the folder of the web pages served at / and /sessions/ID (empty: the source tree's web/ for a server run "
          "from the build tree, else <prefix>/share/starref/web)");
ABSL_FLAG(int32_t, http_request_timeout_s, 60,
          "a connection must bring a whole request (headers and body) within this many seconds of opening or of "
          "its last answer, or it is closed");
ABSL_FLAG(uint32_t, http_max_requests_per_principal, 32,
          "HTTP requests one principal may have in progress at once, watches included (past it: 429)");
ABSL_FLAG(bool, metrics, true, "count calls and samples for GET /metrics (false: no interceptor on gRPC calls)");

namespace {

// How long a drained server keeps its connections after the last call has ended (within
// --shutdown-grace-s): long enough for a client on a loaded machine to read its status.
constexpr absl::Duration kDrainLinger = absl::Milliseconds(250);

int Fail(const std::string& message) {
  std::fprintf(stderr, "starref-server: %s\n", message.c_str());
  return 1;
}

bool IsLoopback(const std::string& listen) {
  const std::string host = listen.substr(0, listen.rfind(':'));
  return host == "127.0.0.1" || host == "localhost" || host == "[::1]" || host == "::1" || host.rfind("127.", 0) == 0;
}

// TLS from --tls-cert/--tls-key (and --client-ca), or plaintext.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ServerCredentials() {
  const std::string cert = absl::GetFlag(FLAGS_tls_cert), key = absl::GetFlag(FLAGS_tls_key);
  const std::string client_ca = absl::GetFlag(FLAGS_client_ca);
  if (cert.empty() != key.empty()) return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  if (cert.empty()) {
    if (!client_ca.empty()) return absl::InvalidArgumentError("--client-ca needs --tls-cert and --tls-key");
    return grpc::InsecureServerCredentials();
  }
  grpc::SslServerCredentialsOptions options(client_ca.empty()
                                                ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                                : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  ASSIGN_OR_RETURN(pair.cert_chain, starref::ReadFileToString(cert));
  ASSIGN_OR_RETURN(pair.private_key, starref::ReadFileToString(key));
  options.pem_key_cert_pairs.push_back(std::move(pair));
  if (!client_ca.empty()) {
    ASSIGN_OR_RETURN(options.pem_root_certs, starref::ReadFileToString(client_ca));
  }
  return grpc::SslServerCredentials(options);
}

}  // namespace

int main(int argc, char** argv) {
  // Flag spelling as in design §9 (--data-dir) as well as Abseil's (--data_dir).
  std::vector<std::string> args(argv, argv + argc);
  for (size_t i = 1; i < args.size(); ++i) {
    std::string& a = args[i];
    if (a.size() < 3 || a[0] != '-' || !std::isalpha(static_cast<unsigned char>(a[a[1] == '-' ? 2 : 1]))) continue;
    const size_t end = std::min(a.find('='), a.size());
    for (size_t k = 2; k < end; ++k) {
      if (a[k] == '-') a[k] = '_';
    }
  }
  std::vector<char*> cargs;
  for (std::string& a : args) cargs.push_back(a.data());
  absl::SetProgramUsageMessage("starref-server --listen ADDR --data-dir DIR [--eop FILE]");
  absl::SetFlagsUsageConfig({.version_string = [] { return std::string(starref::kVersionLine) + "\n"; }});
  absl::ParseCommandLine(static_cast<int>(cargs.size()), cargs.data());

  // Signals are taken synchronously by sigwait below; block them before gRPC starts threads.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  const std::string data_dir = absl::GetFlag(FLAGS_data_dir);
  if (data_dir.empty()) return Fail("--data-dir is required");
  std::error_code ec;
  std::filesystem::create_directories(data_dir, ec);
  if (ec) return Fail(absl::StrFormat("--data-dir %s: cannot create: %s", data_dir, ec.message()));

  std::optional<starref::EopTable> table;
  if (const std::string eop = absl::GetFlag(FLAGS_eop); !eop.empty()) {
    absl::StatusOr<starref::EopTable> loaded = starref::LoadEopTable(eop);
    if (!loaded.ok()) return Fail(std::string(loaded.status().message()));
    table = std::move(*loaded);
  }

  std::unique_ptr<starref::SessionStore> store;
  const std::string store_kind = absl::GetFlag(FLAGS_store);
  const std::string sync = absl::GetFlag(FLAGS_sync);
  if (sync != "full" && sync != "normal") return Fail(absl::StrFormat("--sync %s: must be full or normal", sync));
  if (store_kind == "sqlite") {
    absl::StatusOr<std::unique_ptr<starref::SqliteSessionStore>> opened = starref::SqliteSessionStore::Open(
        data_dir, {.sync = sync == "full" ? starref::StoreSync::kFull : starref::StoreSync::kNormal,
                   .max_bytes = absl::GetFlag(FLAGS_max_store_mb) << 20});
    if (!opened.ok()) return Fail(std::string(opened.status().message()));
    store = std::move(*opened);
  } else if (store_kind == "memory") {
    store = std::make_unique<starref::MemorySessionStore>();
  } else if (store_kind.rfind("postgres://", 0) == 0 || store_kind.rfind("postgresql://", 0) == 0) {
    std::string replica = absl::GetFlag(FLAGS_replica_id);
    if (replica.empty()) {
      char host[256] = {};
      gethostname(host, sizeof host - 1);
      replica = absl::StrFormat("%s-%d", host, getpid());
    }
    absl::StatusOr<std::unique_ptr<starref::PostgresSessionStore>> opened = starref::PostgresSessionStore::Open(
        {.uri = store_kind, .replica_id = replica, .lease_s = absl::GetFlag(FLAGS_lease_s)});
    if (!opened.ok()) return Fail(std::string(opened.status().message()));
    store = std::move(*opened);
  } else {
    return Fail(absl::StrFormat("--store %s: must be sqlite, memory or postgres://…", store_kind));
  }
  starref::CommitQueue queue(store.get());
  starref::SessionRegistry registry(&queue, absl::GetFlag(FLAGS_max_sessions), table ? &*table : nullptr,
                                    absl::GetFlag(FLAGS_max_session_samples));
  absl::StatusOr<starref::RecoveryReport> recovered =
      registry.Recover(std::max(1, absl::GetFlag(FLAGS_recovery_threads)));
  if (!recovered.ok()) return Fail(absl::StrFormat("recovery failed: %s", recovered.status().message()));
  if (store->shared()) {
    std::fprintf(stderr, "starref-server: store %s; sessions are loaded when asked for\n", store->Describe().c_str());
  } else {
    std::fprintf(stderr, "%s",
                 absl::StrFormat("starref-server: store %s; recovered %d sessions (%d active, %d "
                                 "finalised, %d samples replayed) in %.3f s\n",
                                 store->Describe(), recovered->sessions, recovered->active, recovered->finalized,
                                 recovered->samples, recovered->seconds)
                     .c_str());
  }
  const std::string listen = absl::GetFlag(FLAGS_listen);
  const bool loopback = IsLoopback(listen);
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials = ServerCredentials();
  if (!credentials.ok()) return Fail(std::string(credentials.status().message()));
  const bool tls = !absl::GetFlag(FLAGS_tls_cert).empty();
  if (!tls && !loopback && !absl::GetFlag(FLAGS_insecure)) {
    return Fail(absl::StrFormat("--listen %s is not loopback: give --tls-cert and --tls-key, or --insecure", listen));
  }
  const std::string tokens = absl::GetFlag(FLAGS_tokens);
  if (tokens.empty() && !loopback) {
    return Fail(
        absl::StrFormat("--listen %s is not loopback: give --tokens (open access is for loopback only)", listen));
  }
  absl::StatusOr<std::unique_ptr<starref::Authenticator>> auth =
      starref::Authenticator::Create(tokens.empty() ? std::nullopt : std::optional<std::string>(tokens));
  if (!auth.ok()) return Fail(std::string(auth.status().message()));
  if ((*auth)->open()) {
    std::fprintf(stderr,
                 "starref-server: no --tokens: OPEN ACCESS, every caller is an anonymous admin (loopback only)\n");
  } else {
    std::fprintf(stderr, "starref-server: %zu tokens from %s\n", (*auth)->tokens(), tokens.c_str());
  }
  const double rate = absl::GetFlag(FLAGS_max_samples_per_second);
  if (!(rate >= 0) || !std::isfinite(rate)) return Fail("--max-samples-per-second must be 0 or positive");
  const double default_deadline = absl::GetFlag(FLAGS_default_deadline_s);
  if (!(default_deadline >= 0) || !std::isfinite(default_deadline)) {
    return Fail("--default-deadline-s must be 0 or positive");
  }
  starref::StarrefServiceImpl service(&registry,
                                      {.max_batch_samples = absl::GetFlag(FLAGS_max_batch_samples),
                                       .max_sessions_per_principal = absl::GetFlag(FLAGS_max_sessions_per_principal),
                                       .max_streams_per_principal = absl::GetFlag(FLAGS_max_streams_per_principal),
                                       .max_watches_per_principal = absl::GetFlag(FLAGS_max_watches_per_principal),
                                       .max_samples_per_second = rate,
                                       .default_deadline_s = default_deadline},
                                      table ? &*table : nullptr, auth->get());

  starref::Metrics metrics;
  const bool counted = absl::GetFlag(FLAGS_metrics);
  if (counted) {
    starref::Metrics::Install(&metrics);
    metrics.SetScrapeHook([&registry, &store](starref::Metrics& m) {
      m.SetSessions(registry.CountByState());
      m.SetStoreBytes(static_cast<double>(store->SizeBytes()));
    });
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  if (counted) {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(metrics.GrpcInterceptorFactory());
    builder.experimental().SetInterceptorCreators(std::move(interceptors));
  }
  int port = 0;
  builder.AddListeningPort(listen, *credentials, &port);
  builder.RegisterService(&service);
  builder.SetMaxReceiveMessageSize(static_cast<int>(absl::GetFlag(FLAGS_max_message_bytes)));
  builder.SetMaxSendMessageSize(static_cast<int>(absl::GetFlag(FLAGS_max_message_bytes)));
  // Keepalive: ping an idle connection every 60 s, drop it after 20 s without an answer; accept
  // client pings every 10 s or more, also without calls in flight.
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  if (const double idle = absl::GetFlag(FLAGS_max_connection_idle_s); idle > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, static_cast<int>(std::min(idle * 1000, 2e9)));
  }
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) return Fail(absl::StrFormat("--listen %s: cannot listen there", listen));
  // Health answers for the server as a whole ("") and by the service's name, which clients with
  // health checking configured ask about; both turn NOT_SERVING as soon as a drain begins.
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  health->SetServingStatus(starref::v1::StarrefService::service_full_name(), true);
  std::unique_ptr<starref::HttpGateway> http;
  if (const std::string http_listen = absl::GetFlag(FLAGS_http_listen); !http_listen.empty()) {
    if (!tls && !IsLoopback(http_listen) && !absl::GetFlag(FLAGS_insecure)) {
      return Fail(absl::StrFormat("--http-listen %s is not loopback: give --tls-cert and --tls-key, or --insecure",
                                  http_listen));
    }
    if (tokens.empty() && !IsLoopback(http_listen)) {
      return Fail(absl::StrFormat("--http-listen %s is not loopback: give --tokens (open access is for loopback only)",
                                  http_listen));
    }
    starref::HttpOptions o;
    o.listen = http_listen;
    o.tls_cert_path = absl::GetFlag(FLAGS_tls_cert);
    o.tls_key_path = absl::GetFlag(FLAGS_tls_key);
    o.limits.max_body_bytes = static_cast<size_t>(absl::GetFlag(FLAGS_http_max_body_mb)) << 20;
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    o.request_threads =
        absl::GetFlag(FLAGS_http_threads) != 0 ? absl::GetFlag(FLAGS_http_threads) : std::max(8u, cores - 1);
    o.max_watchers = absl::GetFlag(FLAGS_http_max_watchers);
    o.limits.request_timeout = std::chrono::seconds(std::max(1, absl::GetFlag(FLAGS_http_request_timeout_s)));
    o.heartbeat = std::chrono::seconds(std::max(1, absl::GetFlag(FLAGS_http_heartbeat_s)));
    o.max_requests_per_principal = absl::GetFlag(FLAGS_http_max_requests_per_principal);
    o.web_root = starref::WebRoot(absl::GetFlag(FLAGS_web_root));
    o.limits.max_header_bytes = static_cast<size_t>(std::max(1u, absl::GetFlag(FLAGS_http_max_header_kb))) << 10;
    o.limits.max_connections = std::max(1u, absl::GetFlag(FLAGS_http_max_connections));
    const auto list = [](const std::string& text) {
      std::vector<std::string> out;
      for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipWhitespace())) {
        out.emplace_back(absl::StripAsciiWhitespace(item));
      }
      return out;
    };
    o.cors_origins = list(absl::GetFlag(FLAGS_http_cors_origin));
    o.allowed_hosts = list(absl::GetFlag(FLAGS_http_allowed_hosts));
    o.allowed_origins = list(absl::GetFlag(FLAGS_http_allowed_origins));
    o.trusted_proxies = list(absl::GetFlag(FLAGS_http_trusted_proxies));
    http = std::make_unique<starref::HttpGateway>(
        &service, auth->get(), o,
        [&store, &queue]() -> absl::Status {
          if (absl::Status writes = queue.health().WritesSucceed(); !writes.ok()) return writes;
          return store->CheckReachable();
        },
        counted ? &metrics : nullptr);
    absl::StatusOr<int> http_port = http->Start();
    if (!http_port.ok()) return Fail(std::string(http_port.status().message()));
    const std::string http_host = http_listen.substr(0, http_listen.rfind(':'));
    std::fprintf(stderr, "starref-server: HTTP on %s:%d%s (%zu request threads, %zu watchers at most; pages from %s)\n",
                 http_host.c_str(), *http_port, tls ? " (TLS)" : " (plaintext)", o.request_threads, o.max_watchers,
                 o.web_root.c_str());
  }
  const std::string host = listen.substr(0, listen.rfind(':'));
  std::fprintf(stderr, "starref-server listening on %s:%d%s%s\n", host.c_str(), port, tls ? " (TLS)" : " (plaintext)",
               table ? "" : " (no --eop: sessions without their own Earth orientation assume UT1-UTC = 0)");
  std::fflush(stderr);

  int signal_number = 0;
  while (sigwait(&signals, &signal_number) == 0 && signal_number == SIGHUP) {
    const absl::Status reloaded = (*auth)->Reload();
    if (reloaded.ok()) {
      std::fprintf(stderr, "starref-server: SIGHUP: %zu tokens from %s\n", (*auth)->tokens(), tokens.c_str());
    } else {
      std::fprintf(stderr, "starref-server: SIGHUP: kept the previous tokens: %s\n",
                   std::string(reloaded.message()).c_str());
    }
    std::fflush(stderr);
  }
  std::fprintf(stderr, "starref-server: signal %d, shutting down\n", signal_number);
  health->SetServingStatus(false);
  const size_t drained = service.Drain();
  if (http)
    http->Stop();  // its watchers end with UNAVAILABLE and reconnect elsewhere  // open streams end once their batches
                   // are acknowledged, with UNAVAILABLE
  const double grace = absl::GetFlag(FLAGS_shutdown_grace_s);
  const auto grace_ends =
      std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(grace * 1000));
  // Until the drained calls have ended the server still answers — health with NOT_SERVING, so that
  // a balancer polling it moves on; new streams and watches with UNAVAILABLE — within half the grace.
  (void)service.WaitDrained(std::chrono::milliseconds(static_cast<int64_t>(grace * 500)));
  server->Shutdown(grace_ends);
  server->Wait();
  const absl::Time calls_ended = absl::Now();
  registry.StopSync();
  queue.Flush();
  store->ReleaseLeases();  // another server takes the sessions over without waiting out the leases
  // A drained client goes on writing until it has read its status. Were the process to exit at
  // once, the kernel would answer those writes with a reset, and the client could see "Broken
  // pipe" instead of the status; the open connections go on reading a moment longer.
  if (drained > 0) absl::SleepFor(std::min(kDrainLinger, absl::Seconds(grace)) - (absl::Now() - calls_ended));
  std::fprintf(stderr, "starref-server: stopped\n");
  return 0;
}
