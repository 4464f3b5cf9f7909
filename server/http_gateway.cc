#include "server/http_gateway.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <optional>
#include <regex>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/checks.h"
#include "core/retry_hint.h"
#include "core/status_macros.h"
#include "formats/attitude_error_csv.h"
#include "formats/time_scale_header.h"
#include "google/protobuf/wrappers.pb.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/http_server.h"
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

void SetError(HttpResponse& res, const absl::Status& status, int http_status = 0) {
  res.status = http_status != 0 ? http_status : HttpStatusFor(status.code());
  res.body = ErrorJson(status.code(), status.message());
  res.content_type = kJson;
  res.stream = nullptr;
  if (status.code() == absl::StatusCode::kResourceExhausted ||
      (status.code() == absl::StatusCode::kUnavailable && RetryHintSeconds(status.message()))) {
    // The refusal's own hint (whole seconds, at least one), else a second.
    const double seconds = RetryHintSeconds(status.message()).value_or(1);
    res.SetHeader("Retry-After", absl::StrCat(std::max<int64_t>(1, std::llround(std::ceil(seconds)))));
  }
}

HttpResponse ErrorResponse(const absl::Status& status, int http_status = 0) {
  HttpResponse res;
  SetError(res, status, http_status);
  return res;
}

void SetMessage(HttpResponse& res, const google::protobuf::Message& message) {
  res.status = 200;
  res.body = MessageJson(message);
  res.content_type = kJson;
}

// A path that names nothing a route could mean: NUL or other control bytes, or a ".." segment.
bool SuspiciousPath(const std::string& path) {
  for (unsigned char c : path) {
    if (c < 0x20 || c == 0x7f) return true;
  }
  return path == ".." || absl::StrContains(path, "/../") || absl::EndsWith(path, "/..");
}

absl::StatusOr<uint32_t> QueryUint(const HttpRequest& req, const std::string& name) {
  const std::optional<std::string> param = req.Param(name);
  if (!param) return 0;
  const std::string& text = *param;
  uint32_t value = 0;
  if (!absl::SimpleAtoi(text, &value)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s = \"%s\"; must be a whole number", name, Excerpt(text)));
  }
  return value;
}

// The body, if any, parsed into `message`; an empty body is an empty message.
absl::Status ParseBody(const HttpRequest& req, google::protobuf::Message* message) {
  if (absl::StripAsciiWhitespace(req.body).empty()) return absl::OkStatus();
  return ParseMessageJson(req.body, message);
}

// The session id from the path into the request's field; a body naming another is refused.
absl::Status FillSessionId(const HttpRequest& req, std::string* field) {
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
  std::function<absl::Status(HttpGateway*, const Principal&, const HttpRequest&, HttpResponse&)> serve;
  std::regex compiled;
  bool takes_body() const { return method == "POST"; }
};

namespace {

// A unary route: the request from the body and the path, the call as the principal, the answer.
template <typename Request, typename Response>
auto Unary(absl::Status (StarrefServiceImpl::*call)(const Principal&, const Request&, Response*),
           std::function<absl::Status(const HttpRequest&, Request*)> fill) {
  return [call, fill](HttpGateway*, StarrefServiceImpl* service, const Principal& who, const HttpRequest& req,
                      HttpResponse& res) -> absl::Status {
    Request request;
    RETURN_IF_ERROR(fill(req, &request));
    Response response;
    RETURN_IF_ERROR((service->*call)(who, request, &response));
    SetMessage(res, response);
    return absl::OkStatus();
  };
}

template <typename Request>
std::function<absl::Status(const HttpRequest&, Request*)> BodyWithSessionId() {
  return [](const HttpRequest& req, Request* r) {
    RETURN_IF_ERROR(ParseBody(req, r));
    return FillSessionId(req, r->mutable_session_id());
  };
}

template <typename Request>
std::function<absl::Status(const HttpRequest&, Request*)> SessionIdOnly() {
  return [](const HttpRequest& req, Request* r) { return FillSessionId(req, r->mutable_session_id()); };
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
    r.serve = [serve, service = service_](HttpGateway* g, const Principal& who, const HttpRequest& req,
                                          HttpResponse& res) { return serve(g, service, who, req, res); };
    routes_.push_back(std::move(r));
  };
  constexpr char kSession[] = R"(/v1/sessions/([^/:]+))";
  unary("POST", "/v1/sessions", "/v1/sessions",
        Unary(&Svc::CreateSessionAs,
              std::function<absl::Status(const HttpRequest&, v1::CreateSessionRequest*)>(
                  [](const HttpRequest& req, v1::CreateSessionRequest* r) { return ParseBody(req, r); })));
  unary("GET", "/v1/sessions", "/v1/sessions",
        Unary(&Svc::ListSessionsAs, std::function<absl::Status(const HttpRequest&, v1::ListSessionsRequest*)>(
                                        [](const HttpRequest& req, v1::ListSessionsRequest* r) {
                                          ASSIGN_OR_RETURN(const uint32_t size, QueryUint(req, "page_size"));
                                          r->set_page_size(size);
                                          if (std::optional<std::string> token = req.Param("page_token"))
                                            r->set_page_token(*token);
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
              std::function<absl::Status(const HttpRequest&, v1::ConvertReferenceRequest*)>(
                  [](const HttpRequest& req, v1::ConvertReferenceRequest* r) { return ParseBody(req, r); })));
  const auto special =
      [this](std::string method, std::string pattern, std::string name, bool open,
             std::function<absl::Status(HttpGateway*, const Principal&, const HttpRequest&, HttpResponse&)>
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
          [](HttpGateway* g, const Principal& who, const HttpRequest& req, HttpResponse& res) {
            return g->ServeWatch(who, req.matches[1], res);
          });
  special("GET", absl::StrCat(kSession, "/attitude-errors"), "/v1/sessions/{session_id}/attitude-errors", false,
          [](HttpGateway* g, const Principal& who, const HttpRequest& req, HttpResponse& res) {
            return g->ServeAttitudeErrors(who, req, res);
          });
  special("GET", "/healthz", "/healthz", true,
          [](HttpGateway* g, const Principal&, const HttpRequest&, HttpResponse& res) {
            const bool serving = !g->service_->draining();
            res.status = serving ? 200 : 503;
            res.body = serving ? R"({"status":"SERVING"})" : R"({"status":"NOT_SERVING"})";
            res.content_type = kJson;
            return absl::OkStatus();
          });
  special("GET", "/readyz", "/readyz", true,
          [](HttpGateway* g, const Principal&, const HttpRequest&, HttpResponse& res) {
            absl::Status ready = g->service_->draining() ? absl::UnavailableError("draining: the server is stopping")
                                                         : (g->ready_ ? g->ready_() : absl::OkStatus());
            if (!ready.ok()) return ready;
            res.body = R"({"status":"READY"})";
            res.content_type = kJson;
            return absl::OkStatus();
          });
  special("GET", "/metrics", "/metrics", true,
          [](HttpGateway* g, const Principal&, const HttpRequest&, HttpResponse& res) {
            if (g->metrics_ == nullptr) return absl::UnimplementedError("this server keeps no metrics");
            res.body = g->metrics_->Text();
            res.content_type = "text/plain; version=0.0.4; charset=utf-8";
            return absl::OkStatus();
          });
  // The pages: static files that hold no flight data (they fetch it from /v1 with the viewer's
  // token), so served without one, like the health routes.
  const auto page = [special](std::string pattern, std::string name,
                              std::function<std::string(const HttpRequest&)> file) {
    special("GET", std::move(pattern), std::move(name), true,
            [file = std::move(file)](HttpGateway* g, const Principal&, const HttpRequest& req,
                                     HttpResponse& res) { return g->ServePageFile(file(req), res); });
  };
  page("/", "/", [](const HttpRequest&) { return std::string("index.html"); });
  page(R"(/sessions/[^/:]+)", "/sessions/{session_id}",
       [](const HttpRequest&) { return std::string("session.html"); });
  page(R"(/web/([a-z]+\.(?:js|css|html)|lib/dygraph\.min\.(?:js|css)))", "/web/{file}",
       [](const HttpRequest& req) { return std::string(req.matches[1]); });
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

void HttpGateway::AddCors(const HttpRequest& req, HttpResponse& res) const {
  const std::optional<std::string> sent = req.Header("Origin");
  if (options_.cors_origins.empty() || !sent) return;
  const std::string& origin = *sent;
  const bool any =
      std::find(options_.cors_origins.begin(), options_.cors_origins.end(), "*") != options_.cors_origins.end();
  if (!any &&
      std::find(options_.cors_origins.begin(), options_.cors_origins.end(), origin) == options_.cors_origins.end()) {
    return;
  }
  res.SetHeader("Access-Control-Allow-Origin", any ? "*" : origin);
  res.SetHeader("Vary", "Origin");
}

namespace {

// "host:port" of a Host header or an Origin's authority, lower case, the port made explicit.
std::string Authority(absl::string_view host_port, bool tls) {
  std::string a = absl::AsciiStrToLower(host_port);
  const size_t bracket = a.rfind(']');
  const size_t colon = a.rfind(':');
  const bool has_port = colon != std::string::npos && (bracket == std::string::npos || colon > bracket);
  if (!has_port) absl::StrAppend(&a, tls ? ":443" : ":80");
  return a;
}

// An Origin header's scheme and authority ("https://a.example:8444" -> https, a.example:8444).
std::optional<std::pair<std::string, std::string>> OriginParts(absl::string_view origin) {
  const size_t sep = origin.find("://");
  if (sep == absl::string_view::npos) return std::nullopt;
  const std::string scheme = absl::AsciiStrToLower(origin.substr(0, sep));
  if (scheme != "http" && scheme != "https") return std::nullopt;
  return std::make_pair(scheme, Authority(origin.substr(sep + 3), scheme == "https"));
}

bool IsJson(absl::string_view content_type) {
  const absl::string_view media = absl::StripAsciiWhitespace(content_type.substr(0, content_type.find(';')));
  return absl::EqualsIgnoreCase(media, kJson);
}

}  // namespace

std::string HttpGateway::ClientAddress(const HttpRequest& req) const {
  const auto trusted = [&](absl::string_view a) {
    return std::find(options_.trusted_proxies.begin(), options_.trusted_proxies.end(), a) !=
           options_.trusted_proxies.end();
  };
  if (!trusted(req.remote_addr)) return req.remote_addr;
  const std::optional<std::string> forwarded = req.Header("X-Forwarded-For");
  if (!forwarded) return req.remote_addr;
  // The right-most address that is not a trusted proxy: the one the nearest untrusted hop sent.
  std::vector<std::string> hops = absl::StrSplit(*forwarded, ',', absl::SkipWhitespace());
  for (auto hop = hops.rbegin(); hop != hops.rend(); ++hop) {
    const std::string address(absl::StripAsciiWhitespace(*hop));
    if (!trusted(address)) return address;
  }
  return req.remote_addr;
}

absl::Status HttpGateway::CheckHostAndOrigin(const HttpRequest& req) const {
  const std::optional<std::string> host = req.Header("Host");
  if (!hosts_.empty() && host) {
    const std::string authority = Authority(*host, tls_);
    if (std::find(hosts_.begin(), hosts_.end(), authority) == hosts_.end()) {
      return absl::PermissionDeniedError(absl::StrFormat(
          "Host: %s is not a name this server answers to (%s); list it in --http-allowed-hosts", Excerpt(*host),
          absl::StrJoin(hosts_, ", ")));
    }
  }
  const std::optional<std::string> origin = req.Header("Origin");
  if (!origin) return absl::OkStatus();
  const auto listed = [&](const std::vector<std::string>& origins) {
    return std::any_of(origins.begin(), origins.end(),
                       [&](const std::string& o) { return o == "*" || absl::EqualsIgnoreCase(o, *origin); });
  };
  if (listed(options_.allowed_origins) || listed(options_.cors_origins)) return absl::OkStatus();
  // The server's own pages: the Origin names the host the request was sent to.
  const std::optional<std::pair<std::string, std::string>> parts = OriginParts(*origin);
  if (parts && host && parts->second == Authority(*host, parts->first == "https")) return absl::OkStatus();
  return absl::PermissionDeniedError(
      absl::StrFormat("a request from the page of Origin: %s is refused (a cross-site request); list that origin "
                      "in --http-allowed-origins to let its pages call this server",
                      Excerpt(*origin)));
}

HttpAdmission HttpGateway::Admit(HttpRequest& req) {
  HttpAdmission admission;
  const Route* route = nullptr;
  // A refusal counts under its route once one matched, else as "unmatched".
  const auto refuse = [&](const absl::Status& status, int http_status = 0) {
    admission.answer = ErrorResponse(status, http_status);
    AddCors(req, *admission.answer);
    if (metrics_ != nullptr) {
      metrics_->ObserveRequest(route != nullptr ? route->name : "unmatched", admission.answer->status, 0);
    }
    return std::move(admission);
  };
  // The route: the path first (404), then the method (405 naming the ones it has).
  std::vector<std::string> allowed;
  std::smatch match;
  for (const Route& r : routes_) {
    std::smatch m;
    if (!std::regex_match(req.path, m, r.compiled)) continue;
    allowed.push_back(r.method);
    if (route == nullptr && (r.method == req.method || (req.method == "HEAD" && r.method == "GET"))) {
      route = &r;
      match = m;
    }
  }
  if (allowed.empty()) {
    return refuse(absl::NotFoundError(absl::StrFormat("no route %s %s", Excerpt(req.method), Excerpt(req.path))));
  }
  if (req.method == "OPTIONS" && !options_.cors_origins.empty()) {
    HttpResponse preflight;
    AddCors(req, preflight);
    preflight.SetHeader("Access-Control-Allow-Methods", absl::StrJoin(allowed, ", "));
    preflight.SetHeader("Access-Control-Allow-Headers", "Authorization, Content-Type, Accept");
    preflight.SetHeader("Access-Control-Max-Age", "600");
    preflight.status = 204;
    admission.answer = std::move(preflight);
    return admission;
  }
  if (route == nullptr) {
    admission.answer = ErrorResponse(
        absl::UnimplementedError(absl::StrFormat("%s is not a method of %s; it takes %s", Excerpt(req.method),
                                                 Excerpt(req.path), absl::StrJoin(allowed, ", "))),
        405);
    admission.answer->SetHeader("Allow", absl::StrJoin(allowed, ", "));
    AddCors(req, *admission.answer);
    if (metrics_ != nullptr) metrics_->ObserveRequest("unmatched", 405, 0);
    return admission;
  }
  req.matches.assign(match.begin(), match.end());
  if (SuspiciousPath(req.path)) {
    return refuse(absl::InvalidArgumentError("the path holds a control byte or a \"..\" segment"));
  }
  if (absl::Status checked = CheckHostAndOrigin(req); !checked.ok()) return refuse(checked);
  if (req.body_expected) {
    const std::string type = req.Header("Content-Type").value_or("");
    if (!route->takes_body()) {
      return refuse(absl::InvalidArgumentError(absl::StrFormat("%s %s takes no body; send none", req.method,
                                                               route->name)));
    }
    if (!IsJson(type)) {
      return refuse(absl::InvalidArgumentError(absl::StrFormat(
                        "Content-Type: %s is not JSON; the body is proto3 JSON: send it with -H 'Content-Type: "
                        "application/json'",
                        type.empty() ? std::string("(none)") : Excerpt(type))),
                    415);
    }
  }
  const std::string client = ClientAddress(req);
  Principal who;
  std::string entered;  // the principal counted in (Enter), so to count out
  if (!route->open) {
    const std::optional<std::string> authorization = req.Header("Authorization");
    const absl::StatusOr<Principal> found = service_->Authenticate(
        client, authorization ? std::optional<absl::string_view>(*authorization) : std::nullopt,
        client == req.remote_addr ? absl::StrCat("HTTP ", req.remote_addr, ":", req.remote_port)
                                  : absl::StrCat("HTTP ", client, " via ", req.remote_addr, ":", req.remote_port));
    if (!found.ok()) return refuse(found.status());
    if (absl::Status in = Enter(found->name); !in.ok()) return refuse(in);
    who = *found;
    entered = found->name;
  }
  admission.serve = [this, route, who, entered, start = std::chrono::steady_clock::now()](HttpRequest& request,
                                                                                         HttpResponse& res) {
    res.status = 200;
    AddCors(request, res);
    if (absl::Status status = route->serve(this, who, request, res); !status.ok()) SetError(res, status);
    // The request ends with the answer's last byte (a watch's, the attitude errors').
    auto next = std::move(res.done);
    res.done = [this, next, entered, name = route->name, start, http_status = res.status](bool delivered) {
      if (next) next(delivered);
      if (!entered.empty()) Leave(entered);
      if (metrics_ != nullptr) {
        metrics_->ObserveRequest(name, http_status,
                                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      }
    };
  };
  return admission;
}

absl::Status HttpGateway::ServeWatch(const Principal& who, const std::string& session_id, HttpResponse& res) {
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
  res.SetHeader("Cache-Control", "no-cache");
  res.SetHeader("X-Accel-Buffering", "no");  // nginx passes events on at once
  const auto heartbeat = options_.heartbeat;
  res.content_type = "text/event-stream";
  res.stream = [this, watch, heartbeat](std::string& event) {
        std::unique_lock<std::mutex> lock(watch->mu);
        // In slices, so that a stopping server is noticed within a quarter second.
        const auto until = std::chrono::steady_clock::now() + heartbeat;
        while (!watch->pending && !watch->ended && !stopping_ && std::chrono::steady_clock::now() < until) {
          watch->changed.wait_for(lock, std::chrono::milliseconds(250));
        }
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
        return !last;
      };
  res.done = [this, session, handle, who = who.name](bool) {
        session->RemoveWatcher(handle);
        service_->CloseCall(StarrefServiceImpl::CallKind::kWatch, who);
        std::lock_guard<std::mutex> lock(mu_);
        --watchers_;
      };
  return absl::OkStatus();
}

absl::Status HttpGateway::ServeAttitudeErrors(const Principal& who, const HttpRequest& req,
                                              HttpResponse& res) {
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, service_->Visible(who, req.matches[1]));
  ASSIGN_OR_RETURN(const uint32_t asked, QueryUint(req, "page_size"));
  auto errors = std::make_shared<std::vector<EpochError>>();
  ASSIGN_OR_RETURN(const uint32_t max_points, QueryUint(req, "max_points"));
  ASSIGN_OR_RETURN(std::vector<EpochError> all, session->AttitudeErrors());
  *errors = KeepEvenlySpaced(std::move(all), max_points);
  const TimeScale scale = session->time_scale();
  const size_t page = asked == 0 ? 10000 : std::min<size_t>(asked, kMaxErrorsPerPage);
  const bool csv = absl::StrContains(req.Header("Accept").value_or(""), "text/csv");
  // Written page by page as the client takes them, never as one body in memory.
  res.content_type = csv ? "text/csv; charset=utf-8" : "application/x-ndjson";
  res.stream = [errors, scale, page, csv, next = size_t{0}](std::string& chunk) mutable {
        if (csv && next == 0) absl::StrAppend(&chunk, CsvPreamble(scale), "\n", kAttitudeErrorCsvHeader, "\n");
        const size_t end = std::min(errors->size(), next + page);
        if (csv) {
          for (; next < end; ++next) absl::StrAppend(&chunk, AttitudeErrorCsvRow((*errors)[next], scale), "\n");
        } else {
          v1::ListAttitudeErrorsResponse response;
          for (; next < end; ++next) AppendAttitudeError((*errors)[next], scale, response.mutable_errors());
          absl::StrAppend(&chunk, MessageJson(response), "\n");
        }
        return next < errors->size();
      };
  return absl::OkStatus();
}

absl::Status HttpGateway::ServePageFile(const std::string& name, HttpResponse& res) const {
  if (options_.web_root.empty()) return absl::NotFoundError("this server serves no pages");
  ASSIGN_OR_RETURN(const WebAsset asset, ReadWebAsset(options_.web_root, name));
  // Nothing from another origin, ever: the pages carry their scripts and styles, and talk only
  // to this server. Inline styles are allowed because the chart library sets them.
  res.SetHeader("Content-Security-Policy",
                 "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
                 "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'");
  res.SetHeader("X-Content-Type-Options", "nosniff");
  res.SetHeader("Cache-Control", "no-cache");
  res.body = asset.bytes;
  res.content_type = asset.content_type;
  return absl::OkStatus();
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
  tls_ = !options_.tls_cert_path.empty();
  HttpServer::Options o;
  o.host = host;
  o.port = port;
  o.tls_cert_path = options_.tls_cert_path;
  o.tls_key_path = options_.tls_key_path;
  o.worker_threads = options_.request_threads + options_.max_watchers;
  o.limits = options_.limits;
  server_ = std::make_unique<HttpServer>(
      std::move(o), [this](HttpRequest& req) { return Admit(req); },
      [this](int status, const std::string& message) {
        if (metrics_ != nullptr) metrics_->ObserveRequest("unmatched", status, 0);
        const absl::StatusCode code = status == 413 || status == 431 ? absl::StatusCode::kResourceExhausted
                                      : status >= 500                ? absl::StatusCode::kInternal
                                                                     : absl::StatusCode::kInvalidArgument;
        return ErrorResponse(absl::Status(code, message), status);
      },
      [](const std::string& peer, const std::string& why) {
        std::fprintf(stderr, "starref-server: HTTP: closed the connection from %s: %s\n", peer.c_str(), why.c_str());
      });
  absl::StatusOr<int> bound = server_->Start();
  if (!bound.ok()) {
    return absl::Status(bound.status().code(), absl::StrCat("--http-listen ", options_.listen, ": ",
                                                            bound.status().message()));
  }
  port_ = *bound;
  // The names this server answers to, with the port it bound.
  const std::vector<std::string> names =
      !options_.allowed_hosts.empty()
          ? options_.allowed_hosts
          : std::vector<std::string>{absl::StrCat(host.find(':') != std::string::npos ? "[" + host + "]" : host, ":",
                                                  port_),
                                     absl::StrCat("localhost:", port_), absl::StrCat("127.0.0.1:", port_),
                                     absl::StrCat("[::1]:", port_)};
  hosts_.clear();
  if (auth_ == nullptr || auth_->open() || !options_.allowed_hosts.empty()) {
    for (const std::string& n : names) hosts_.push_back(Authority(n, tls_));
  }
  return port_;
}

void HttpGateway::Stop() {
  stopping_ = true;
  if (server_) server_->Stop();
}

}  // namespace starref
