#include "server/http_gateway.h"

#include <arpa/inet.h>
#include <dirent.h>
#include <netdb.h>
#include <sys/socket.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <regex>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/checks.h"
#include "core/retry_hint.h"
#include "core/status_macros.h"
#include "formats/attitude_error_csv.h"
#include "formats/time_scale_header.h"
#include "google/protobuf/wrappers.pb.h"
#include "httplib.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/metrics.h"
#include "web/web_assets.h"

namespace starref {
namespace {

constexpr char kJson[] = "application/json";

// The standard mapping of gRPC codes to HTTP statuses (google.rpc.Code's documentation).
int HttpStatusFor(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk: return 200;
    case absl::StatusCode::kCancelled: return 499;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kOutOfRange: return 400;
    case absl::StatusCode::kDeadlineExceeded: return 504;
    case absl::StatusCode::kNotFound: return 404;
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kAborted: return 409;
    case absl::StatusCode::kPermissionDenied: return 403;
    case absl::StatusCode::kUnauthenticated: return 401;
    case absl::StatusCode::kResourceExhausted: return 429;
    case absl::StatusCode::kUnimplemented: return 501;
    case absl::StatusCode::kUnavailable: return 503;
    default: return 500;
  }
}

std::string ErrorJson(absl::StatusCode code, absl::string_view message) {
  google::protobuf::StringValue text;  // printed by MessageJson: escaped as proto3 JSON escapes a string
  text.set_value(std::string(message));
  return absl::StrFormat("{\"code\":%d,\"status\":\"%s\",\"message\":%s}", static_cast<int>(code),
                         absl::StatusCodeToString(code), MessageJson(text));
}

void SetError(httplib::Response& res, const absl::Status& status, int http_status = 0) {
  res.status = http_status != 0 ? http_status : HttpStatusFor(status.code());
  res.set_content(ErrorJson(status.code(), status.message()), kJson);
  if (status.code() == absl::StatusCode::kResourceExhausted ||
      (status.code() == absl::StatusCode::kUnavailable && RetryHintSeconds(status.message()))) {
    // The refusal's own hint (whole seconds, at least one), else a second.
    const double seconds = RetryHintSeconds(status.message()).value_or(1);
    res.set_header("Retry-After", absl::StrCat(std::max<int64_t>(1, std::llround(std::ceil(seconds)))));
  }
}

void SetMessage(httplib::Response& res, const google::protobuf::Message& message) {
  res.status = 200;
  res.set_content(MessageJson(message), kJson);
}

// A path that names nothing a route could mean: NUL or other control bytes, or a ".." segment.
bool SuspiciousPath(const std::string& path) {
  for (unsigned char c : path) {
    if (c < 0x20 || c == 0x7f) return true;
  }
  return path == ".." || absl::StrContains(path, "/../") || absl::EndsWith(path, "/..");
}

absl::StatusOr<uint32_t> QueryUint(const httplib::Request& req, const std::string& name) {
  if (!req.has_param(name.c_str())) return 0;
  const std::string text = req.get_param_value(name.c_str());
  uint32_t value = 0;
  if (!absl::SimpleAtoi(text, &value)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s = \"%s\"; must be a whole number", name, Excerpt(text)));
  }
  return value;
}

// The body, if any, parsed into `message`; an empty body is an empty message.
absl::Status ParseBody(const httplib::Request& req, google::protobuf::Message* message) {
  if (absl::StripAsciiWhitespace(req.body).empty()) return absl::OkStatus();
  return ParseMessageJson(req.body, message);
}

// The session id from the path into the request's field; a body naming another is refused.
absl::Status FillSessionId(const httplib::Request& req, std::string* field) {
  const std::string from_path = req.matches[1];
  if (!field->empty() && *field != from_path) {
    return absl::InvalidArgumentError(
        absl::StrFormat("session_id = \"%s\" in the body, but the path names \"%s\"; leave it out of the body",
                        Excerpt(*field), Excerpt(from_path)));
  }
  *field = from_path;
  return absl::OkStatus();
}

}  // namespace

struct HttpGateway::Route {
  std::string method;
  std::string pattern;  // the path as a regular expression; groups are path parameters
  std::string name;     // the route as documented, the label of its metrics
  bool open = false;    // answered without a token (health, readiness, metrics)
  std::function<absl::Status(HttpGateway*, const Principal&, const httplib::Request&, httplib::Response&)> serve;
  std::regex compiled;
};

namespace {

// A unary route: the request from the body and the path, the call as the principal, the answer.
template <typename Request, typename Response>
auto Unary(absl::Status (StarrefServiceImpl::*call)(const Principal&, const Request&, Response*),
           std::function<absl::Status(const httplib::Request&, Request*)> fill) {
  return [call, fill](HttpGateway*, StarrefServiceImpl* service, const Principal& who, const httplib::Request& req,
                      httplib::Response& res) -> absl::Status {
    Request request;
    RETURN_IF_ERROR(fill(req, &request));
    Response response;
    RETURN_IF_ERROR((service->*call)(who, request, &response));
    SetMessage(res, response);
    return absl::OkStatus();
  };
}

template <typename Request>
std::function<absl::Status(const httplib::Request&, Request*)> BodyWithSessionId() {
  return [](const httplib::Request& req, Request* r) {
    RETURN_IF_ERROR(ParseBody(req, r));
    return FillSessionId(req, r->mutable_session_id());
  };
}

template <typename Request>
std::function<absl::Status(const httplib::Request&, Request*)> SessionIdOnly() {
  return [](const httplib::Request& req, Request* r) { return FillSessionId(req, r->mutable_session_id()); };
}

}  // namespace

// A server-sent-events watcher: the newest estimate waits in `pending` (a slow reader skips the
// ones in between), `ended` once the session is finalised (after its final estimate) or deleted.
class HttpGateway::Watch {
 public:
  std::mutex mu;
  std::condition_variable changed;
  std::optional<v1::RunningEstimate> pending;
  std::optional<absl::Status> ended;
  uint64_t next_event_id = 1;
};

HttpGateway::HttpGateway(StarrefServiceImpl* service, const Authenticator* auth, HttpOptions options,
                         std::function<absl::Status()> ready, Metrics* metrics)
    : service_(service), auth_(auth), options_(std::move(options)), ready_(std::move(ready)), metrics_(metrics) {
  AddRoutes();
}

HttpGateway::~HttpGateway() { Stop(); }

void HttpGateway::AddRoutes() {
  using Svc = StarrefServiceImpl;
  const auto unary = [this](std::string method, std::string pattern, std::string name, auto serve) {
    Route r;
    r.method = std::move(method);
    r.pattern = std::move(pattern);
    r.name = std::move(name);
    r.serve = [serve, service = service_](HttpGateway* g, const Principal& who, const httplib::Request& req,
                                          httplib::Response& res) { return serve(g, service, who, req, res); };
    routes_.push_back(std::move(r));
  };
  constexpr char kSession[] = R"(/v1/sessions/([^/:]+))";
  unary("POST", "/v1/sessions", "/v1/sessions",
        Unary(&Svc::CreateSessionAs,
              std::function<absl::Status(const httplib::Request&, v1::CreateSessionRequest*)>(
                  [](const httplib::Request& req, v1::CreateSessionRequest* r) { return ParseBody(req, r); })));
  unary("GET", "/v1/sessions", "/v1/sessions",
        Unary(&Svc::ListSessionsAs, std::function<absl::Status(const httplib::Request&, v1::ListSessionsRequest*)>(
                                        [](const httplib::Request& req, v1::ListSessionsRequest* r) {
                                          ASSIGN_OR_RETURN(const uint32_t size, QueryUint(req, "page_size"));
                                          r->set_page_size(size);
                                          if (req.has_param("page_token"))
                                            r->set_page_token(req.get_param_value("page_token"));
                                          return absl::OkStatus();
                                        })));
  unary("GET", kSession, "/v1/sessions/{session_id}",
        Unary(&Svc::GetSessionAs, SessionIdOnly<v1::GetSessionRequest>()));
  unary("DELETE", kSession, "/v1/sessions/{session_id}",
        Unary(&Svc::DeleteSessionAs, SessionIdOnly<v1::DeleteSessionRequest>()));
  unary("POST", absl::StrCat(kSession, "/batches"), "/v1/sessions/{session_id}/batches",
        Unary(&Svc::AppendBatchAs, BodyWithSessionId<v1::AppendBatchRequest>()));
  unary("POST", absl::StrCat(kSession, ":finalize"), "/v1/sessions/{session_id}:finalize",
        Unary(&Svc::FinalizeSessionAs, BodyWithSessionId<v1::FinalizeSessionRequest>()));
  unary("GET", absl::StrCat(kSession, "/summary"), "/v1/sessions/{session_id}/summary",
        Unary(&Svc::GetSummaryAs, SessionIdOnly<v1::GetSummaryRequest>()));
  unary("POST", "/v1/convert-reference", "/v1/convert-reference",
        Unary(&Svc::ConvertReferenceAs,
              std::function<absl::Status(const httplib::Request&, v1::ConvertReferenceRequest*)>(
                  [](const httplib::Request& req, v1::ConvertReferenceRequest* r) { return ParseBody(req, r); })));
  const auto special =
      [this](std::string method, std::string pattern, std::string name, bool open,
             std::function<absl::Status(HttpGateway*, const Principal&, const httplib::Request&, httplib::Response&)>
                 serve) {
        Route r;
        r.method = std::move(method);
        r.pattern = std::move(pattern);
        r.name = std::move(name);
        r.open = open;
        r.serve = std::move(serve);
        routes_.push_back(std::move(r));
      };
  special("GET", absl::StrCat(kSession, "/watch"), "/v1/sessions/{session_id}/watch", false,
          [](HttpGateway* g, const Principal& who, const httplib::Request& req, httplib::Response& res) {
            return g->ServeWatch(who, req.matches[1], res);
          });
  special("GET", absl::StrCat(kSession, "/attitude-errors"), "/v1/sessions/{session_id}/attitude-errors", false,
          [](HttpGateway* g, const Principal& who, const httplib::Request& req, httplib::Response& res) {
            return g->ServeAttitudeErrors(who, req, res);
          });
  special("GET", "/healthz", "/healthz", true,
          [](HttpGateway* g, const Principal&, const httplib::Request&, httplib::Response& res) {
            const bool serving = !g->service_->draining();
            res.status = serving ? 200 : 503;
            res.set_content(serving ? R"({"status":"SERVING"})" : R"({"status":"NOT_SERVING"})", kJson);
            return absl::OkStatus();
          });
  special("GET", "/readyz", "/readyz", true,
          [](HttpGateway* g, const Principal&, const httplib::Request&, httplib::Response& res) {
            absl::Status ready = g->service_->draining() ? absl::UnavailableError("draining: the server is stopping")
                                                         : (g->ready_ ? g->ready_() : absl::OkStatus());
            if (!ready.ok()) return ready;
            res.set_content(R"({"status":"READY"})", kJson);
            return absl::OkStatus();
          });
  special("GET", "/metrics", "/metrics", true,
          [](HttpGateway* g, const Principal&, const httplib::Request&, httplib::Response& res) {
            if (g->metrics_ == nullptr) return absl::UnimplementedError("this server keeps no metrics");
            res.set_content(g->metrics_->Text(), "text/plain; version=0.0.4; charset=utf-8");
            return absl::OkStatus();
          });
  // The pages: static files that hold no flight data (they fetch it from /v1 with the viewer's
  // token), so served without one, like the health routes.
  const auto page = [special](std::string pattern, std::string name,
                              std::function<std::string(const httplib::Request&)> file) {
    special("GET", std::move(pattern), std::move(name), true,
            [file = std::move(file)](HttpGateway* g, const Principal&, const httplib::Request& req,
                                     httplib::Response& res) { return g->ServePageFile(file(req), res); });
  };
  page("/", "/", [](const httplib::Request&) { return std::string("index.html"); });
  page(R"(/sessions/[^/:]+)", "/sessions/{session_id}",
       [](const httplib::Request&) { return std::string("session.html"); });
  page(R"(/web/([a-z]+\.(?:js|css|html)|lib/dygraph\.min\.(?:js|css)))", "/web/{file}",
       [](const httplib::Request& req) { return std::string(req.matches[1]); });
  for (Route& r : routes_) r.compiled = std::regex(r.pattern);
}

absl::Status HttpGateway::Enter(const std::string& who) {
  std::lock_guard<std::mutex> lock(mu_);
  size_t& n = requests_of_[who];
  if (options_.max_requests_per_principal > 0 && n >= options_.max_requests_per_principal) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "principal %s has %d HTTP requests in progress, its limit (--http-max-requests-per-principal)", who, n));
  }
  ++n;
  return absl::OkStatus();
}

void HttpGateway::Leave(const std::string& who) {
  std::lock_guard<std::mutex> lock(mu_);
  if (auto it = requests_of_.find(who); it != requests_of_.end() && --it->second == 0) requests_of_.erase(it);
}

void HttpGateway::AddCors(const httplib::Request& req, httplib::Response& res) const {
  if (options_.cors_origins.empty() || !req.has_header("Origin")) return;
  const std::string origin = req.get_header_value("Origin");
  const bool any =
      std::find(options_.cors_origins.begin(), options_.cors_origins.end(), "*") != options_.cors_origins.end();
  if (!any &&
      std::find(options_.cors_origins.begin(), options_.cors_origins.end(), origin) == options_.cors_origins.end()) {
    return;
  }
  res.set_header("Access-Control-Allow-Origin", any ? "*" : origin);
  res.set_header("Vary", "Origin");
}

void HttpGateway::Handle(const Route& route, const httplib::Request& req, httplib::Response& res) {
  const auto start = std::chrono::steady_clock::now();
  const std::string peer = absl::StrCat(req.remote_addr, ":", req.remote_port);
  Busy(peer, 1);
  res.status = 200;  // what a route that sets none answers (cpp-httplib's own default is -1 until it writes)
  AddCors(req, res);
  absl::Status status;
  std::string principal;  // entered (Enter), so to leave
  if (SuspiciousPath(req.path)) {
    status = absl::InvalidArgumentError("the path holds a control byte or a \"..\" segment");
  } else if (route.open) {
    status = route.serve(this, Principal{}, req, res);
  } else {
    const bool has_authorization = req.has_header("Authorization");
    const std::string authorization = has_authorization ? req.get_header_value("Authorization") : "";
    const absl::StatusOr<Principal> who =
        auth_ != nullptr
            ? auth_->Authenticate(has_authorization ? std::optional<absl::string_view>(authorization) : std::nullopt)
            : absl::StatusOr<Principal>(Principal{.name = "anonymous", .role = Role::kAdmin});
    status = who.ok() ? Enter(who->name) : who.status();
    if (status.ok()) principal = who->name;
    if (status.ok()) status = route.serve(this, *who, req, res);
  }
  if (!status.ok()) SetError(res, status);
  // The request ends now, or for a streamed answer (a watch, the attitude errors) with its last
  // byte, when cpp-httplib calls the stream's releaser.
  const auto finish = [this, peer, principal, name = route.name, start, http_status = res.status] {
    Busy(peer, -1);
    if (!principal.empty()) Leave(principal);
    if (metrics_ != nullptr) {
      metrics_->ObserveRequest(name, http_status,
                               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
  };
  if (res.is_chunked_content_provider_) {
    auto releaser = res.content_provider_resource_releaser_;
    res.content_provider_resource_releaser_ = [releaser, finish](bool success) {
      if (releaser) releaser(success);
      finish();
    };
  } else {
    finish();
  }
}

absl::Status HttpGateway::ServeWatch(const Principal& who, const std::string& session_id, httplib::Response& res) {
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, service_->Visible(who, session_id));
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return absl::UnavailableError("the server is stopping; watch again on its return");
    if (watchers_ >= options_.max_watchers) {
      return absl::UnavailableError(absl::StrFormat(
          "%d server-sent-event watchers are open, this server's limit (--http-max-watchers); watch over gRPC or "
          "retry later",
          watchers_));
    }
    ++watchers_;
  }
  if (absl::Status opened = service_->OpenCall(StarrefServiceImpl::CallKind::kWatch, who.name); !opened.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    --watchers_;
    return opened;
  }
  auto watch = std::make_shared<Watch>();
  std::weak_ptr<Watch> weak = watch;
  const int handle = session->AddWatcher(
      [weak](const v1::RunningEstimate& e) {
        if (std::shared_ptr<Watch> w = weak.lock()) {
          std::lock_guard<std::mutex> lock(w->mu);
          w->pending = e;
          w->changed.notify_all();
        }
      },
      [weak](const absl::Status& status) {
        if (std::shared_ptr<Watch> w = weak.lock()) {
          std::lock_guard<std::mutex> lock(w->mu);
          w->ended = status;
          w->changed.notify_all();
        }
      });
  if (absl::StatusOr<v1::RunningEstimate> latest = session->Latest(); latest.ok()) {
    std::lock_guard<std::mutex> lock(watch->mu);
    if (!watch->pending) watch->pending = *latest;
  }
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");  // nginx passes events on at once
  const auto heartbeat = options_.heartbeat;
  res.set_chunked_content_provider(
      "text/event-stream",
      [this, watch, heartbeat](size_t, httplib::DataSink& sink) {
        std::unique_lock<std::mutex> lock(watch->mu);
        // In slices, so that a stopping server is noticed within a quarter second.
        const auto until = std::chrono::steady_clock::now() + heartbeat;
        while (!watch->pending && !watch->ended && !stopping_ && std::chrono::steady_clock::now() < until) {
          watch->changed.wait_for(lock, std::chrono::milliseconds(250));
        }
        std::string event;
        bool last = false;
        if (watch->pending) {
          event = absl::StrFormat("id: %d\ndata: %s\n\n", watch->next_event_id++, MessageJson(*watch->pending));
          watch->pending.reset();
        } else if (watch->ended) {
          if (!watch->ended->ok()) {
            event =
                absl::StrCat("event: error\ndata: ", ErrorJson(watch->ended->code(), watch->ended->message()), "\n\n");
          }
          last = true;
        } else {
          if (stopping_) {
            event = absl::StrCat(
                "event: error\ndata: ",
                ErrorJson(absl::StatusCode::kUnavailable, "the server is stopping; watch again on its return"), "\n\n");
            last = true;
          } else {
            event = ": heartbeat\n\n";
          }
        }
        lock.unlock();
        if (!event.empty() && !sink.write(event.data(), event.size())) return false;
        if (last) sink.done();
        return true;
      },
      [this, session, handle, who = who.name](bool) {
        session->RemoveWatcher(handle);
        service_->CloseCall(StarrefServiceImpl::CallKind::kWatch, who);
        std::lock_guard<std::mutex> lock(mu_);
        --watchers_;
      });
  return absl::OkStatus();
}

absl::Status HttpGateway::ServeAttitudeErrors(const Principal& who, const httplib::Request& req,
                                              httplib::Response& res) {
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, service_->Visible(who, req.matches[1]));
  ASSIGN_OR_RETURN(const uint32_t asked, QueryUint(req, "page_size"));
  auto errors = std::make_shared<std::vector<EpochError>>();
  ASSIGN_OR_RETURN(const uint32_t max_points, QueryUint(req, "max_points"));
  ASSIGN_OR_RETURN(std::vector<EpochError> all, session->AttitudeErrors());
  *errors = KeepEvenlySpaced(std::move(all), max_points);
  const TimeScale scale = session->time_scale();
  const size_t page = asked == 0 ? 10000 : std::min<size_t>(asked, kMaxErrorsPerPage);
  const bool csv = absl::StrContains(req.get_header_value("Accept"), "text/csv");
  // Written page by page as the client takes them, never as one body in memory.
  res.set_chunked_content_provider(
      csv ? "text/csv; charset=utf-8" : "application/x-ndjson",
      [errors, scale, page, csv, next = size_t{0}](size_t, httplib::DataSink& sink) mutable {
        std::string chunk;
        if (csv && next == 0) absl::StrAppend(&chunk, CsvPreamble(scale), "\n", kAttitudeErrorCsvHeader, "\n");
        const size_t end = std::min(errors->size(), next + page);
        if (csv) {
          for (; next < end; ++next) absl::StrAppend(&chunk, AttitudeErrorCsvRow((*errors)[next], scale), "\n");
        } else {
          v1::ListAttitudeErrorsResponse response;
          for (; next < end; ++next) AppendAttitudeError((*errors)[next], scale, response.mutable_errors());
          absl::StrAppend(&chunk, MessageJson(response), "\n");
        }
        if (!chunk.empty() && !sink.write(chunk.data(), chunk.size())) return false;
        if (next >= errors->size()) sink.done();
        return true;
      });
  return absl::OkStatus();
}

absl::Status HttpGateway::ServePageFile(const std::string& name, httplib::Response& res) const {
  if (options_.web_root.empty()) return absl::NotFoundError("this server serves no pages");
  ASSIGN_OR_RETURN(const WebAsset asset, ReadWebAsset(options_.web_root, name));
  // Nothing from another origin, ever: the pages carry their scripts and styles, and talk only
  // to this server. Inline styles are allowed because the chart library sets them.
  res.set_header("Content-Security-Policy",
                 "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
                 "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Cache-Control", "no-cache");
  res.set_content(asset.bytes, asset.content_type);
  return absl::OkStatus();
}

void HttpGateway::Busy(const std::string& peer, int delta) {
  std::lock_guard<std::mutex> lock(mu_);
  if ((busy_peers_[peer] += delta) <= 0) busy_peers_.erase(peer);
}

void HttpGateway::ReapSlowConnections() {
  struct Seen {
    std::string peer;
    std::chrono::steady_clock::time_point idle_since;
  };
  std::map<int, Seen> seen;
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    changed_.wait_for(lock, std::chrono::seconds(1));
    if (stopping_) break;
    const std::map<std::string, int> busy = busy_peers_;
    lock.unlock();
    const auto now = std::chrono::steady_clock::now();
    std::map<int, Seen> still;
    // The process's sockets whose local port is the HTTP port and that have a peer: its
    // connections (the listening socket has none).
    if (DIR* dir = opendir("/proc/self/fd")) {
      while (dirent* e = readdir(dir)) {
        int fd = 0;
        if (!absl::SimpleAtoi(e->d_name, &fd)) continue;
        sockaddr_storage local{}, remote{};
        socklen_t local_size = sizeof(local), remote_size = sizeof(remote);
        if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &local_size) != 0) continue;
        if (local.ss_family != AF_INET && local.ss_family != AF_INET6) continue;
        const int local_port = ntohs(local.ss_family == AF_INET ? reinterpret_cast<sockaddr_in*>(&local)->sin_port
                                                                : reinterpret_cast<sockaddr_in6*>(&local)->sin6_port);
        if (local_port != port_) continue;
        if (getpeername(fd, reinterpret_cast<sockaddr*>(&remote), &remote_size) != 0) continue;
        char host[NI_MAXHOST], service[NI_MAXSERV];
        if (getnameinfo(reinterpret_cast<sockaddr*>(&remote), remote_size, host, sizeof(host), service, sizeof(service),
                        NI_NUMERICHOST | NI_NUMERICSERV) != 0) {
          continue;
        }
        const std::string peer = absl::StrCat(host, ":", service);
        const auto known = seen.find(fd);
        Seen s = known != seen.end() && known->second.peer == peer ? known->second : Seen{peer, now};
        if (busy.count(peer) > 0) s.idle_since = now;
        if (now - s.idle_since > std::chrono::seconds(options_.request_timeout_s)) {
          std::fprintf(stderr, "starref-server: HTTP: closed the connection from %s: no whole request in %d s\n",
                       peer.c_str(), options_.request_timeout_s);
          shutdown(fd, SHUT_RDWR);
          continue;
        }
        still[fd] = s;
      }
      closedir(dir);
    }
    seen = std::move(still);
    lock.lock();
  }
}

absl::StatusOr<int> HttpGateway::Start() {
  const size_t colon = options_.listen.rfind(':');
  if (colon == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrFormat("--http-listen %s; must be HOST:PORT", options_.listen));
  }
  std::string host = options_.listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = 0;
  if (!absl::SimpleAtoi(options_.listen.substr(colon + 1), &port) || port < 0 || port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--http-listen %s: the port must be 0 to 65535", options_.listen));
  }
  if (!options_.tls_cert_path.empty()) {
    auto tls = std::make_unique<httplib::SSLServer>(options_.tls_cert_path.c_str(), options_.tls_key_path.c_str());
    if (!tls->is_valid()) {
      return absl::InvalidArgumentError(absl::StrFormat("--http-listen: cannot load the TLS certificate %s and key %s",
                                                        options_.tls_cert_path, options_.tls_key_path));
    }
    server_ = std::move(tls);
  } else {
    server_ = std::make_unique<httplib::Server>();
  }
  const size_t threads = options_.request_threads + options_.max_watchers;
  server_->new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  server_->set_payload_max_length(options_.max_body_bytes);
  // Small answers go out at once (Nagle's algorithm with the client's delayed ACK holds each
  // one back by 40 ms).
  server_->set_tcp_nodelay(true);
  server_->set_read_timeout(options_.read_timeout_s, 0);
  server_->set_write_timeout(options_.write_timeout_s, 0);
  server_->set_keep_alive_timeout(options_.keep_alive_timeout_s);
  for (const Route& route : routes_) {
    const auto handler = [this, &route](const httplib::Request& req, httplib::Response& res) {
      Handle(route, req, res);
    };
    if (route.method == "GET") server_->Get(route.pattern, handler);
    if (route.method == "POST") server_->Post(route.pattern, handler);
    if (route.method == "DELETE") server_->Delete(route.pattern, handler);
  }
  // A route's path with another method: 405 naming the methods it has.
  server_->set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    std::vector<std::string> allowed;
    bool method_matches = false;
    for (const Route& route : routes_) {
      if (!std::regex_match(req.path, route.compiled)) continue;
      allowed.push_back(route.method);
      method_matches |= route.method == req.method || (req.method == "HEAD" && route.method == "GET");
    }
    if (req.method == "OPTIONS" && !options_.cors_origins.empty() && !allowed.empty()) {
      AddCors(req, res);
      res.set_header("Access-Control-Allow-Methods", absl::StrJoin(allowed, ", "));
      res.set_header("Access-Control-Allow-Headers", "Authorization, Content-Type, Accept");
      res.set_header("Access-Control-Max-Age", "600");
      res.status = 204;
      return httplib::Server::HandlerResponse::Handled;
    }
    if (allowed.empty() || method_matches) return httplib::Server::HandlerResponse::Unhandled;
    res.set_header("Allow", absl::StrJoin(allowed, ", "));
    SetError(res,
             absl::InvalidArgumentError(absl::StrFormat("%s is not a method of %s; it takes %s", Excerpt(req.method),
                                                        Excerpt(req.path), absl::StrJoin(allowed, ", "))),
             405);
    return httplib::Server::HandlerResponse::Handled;
  });
  // What the library answers by itself (no route, a body too large, a request it cannot read)
  // gets the same JSON as every other error; answers that have theirs keep them.
  server_->set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request& req,
                                                                         httplib::Response& res) {
    if (!res.body.empty() || res.is_chunked_content_provider_) return httplib::Server::HandlerResponse::Unhandled;
    if (res.status == 404) {
      SetError(res, absl::NotFoundError(absl::StrFormat("no route %s %s", Excerpt(req.method), Excerpt(req.path))));
    } else if (res.status == 413) {
      SetError(res,
               absl::ResourceExhaustedError(
                   absl::StrFormat("the body is larger than %d bytes (--http-max-body-mb)", options_.max_body_bytes)),
               413);
    } else {
      SetError(res, absl::InvalidArgumentError(absl::StrFormat("the request could not be read (HTTP %d)", res.status)),
               res.status);
    }
    if (metrics_ != nullptr) metrics_->ObserveRequest("unmatched", res.status, 0);
    return httplib::Server::HandlerResponse::Handled;
  }));
  server_->set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
    SetError(res, absl::InternalError("the request failed inside the server"));
  });
  const int bound = port == 0 ? server_->bind_to_any_port(host) : (server_->bind_to_port(host, port) ? port : -1);
  if (bound <= 0)
    return absl::UnavailableError(absl::StrFormat("--http-listen %s: cannot listen there", options_.listen));
  port_ = bound;
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  reaper_ = std::thread([this] { ReapSlowConnections(); });
  return bound;
}

void HttpGateway::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  changed_.notify_all();
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
  if (reaper_.joinable()) reaper_.join();
}

}  // namespace starref
