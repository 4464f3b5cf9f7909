// http_gateway.h — the service's HTTP/JSON face (starref-server --http-listen): the same calls,
// sessions, durability and security as gRPC, for tools that speak HTTP and JSON (design §10).
//
// Every route calls the unary body the gRPC face calls (StarrefServiceImpl::…As); bodies and
// answers are the proto3 JSON of the request and response messages, field names as in the proto
// (the JSON the command line prints). Path parameters fill request fields, the body is the rest of
// the request. Errors are {"code": N, "status": "NAME", "message": "…"} with the HTTP status of
// the standard gRPC→HTTP mapping. Watches are server-sent events; attitude errors stream as NDJSON
// pages or, with Accept: text/csv, as the CSV `starref errors` writes.
//
// The connections are server/http_server's: a request's head is bounded and judged (route, origin,
// host, content type, token) before its body is read. A request is answered on a worker thread,
// and a watcher holds its thread for as long as it watches: the pool is sized for the requests
// plus the watchers admitted, and a watcher past that bound is refused (503) rather than left
// waiting for a thread.
#ifndef STARREF_SERVER_HTTP_GATEWAY_H_
#define STARREF_SERVER_HTTP_GATEWAY_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/access.h"
#include "server/http_server.h"
#include "server/service.h"

namespace starref {



class Metrics;

struct HttpOptions {
  std::string listen;                       // HOST:PORT (port 0: any free port)
  std::string tls_cert_path, tls_key_path;  // both set: HTTPS
  HttpLimits limits;                        // what a request may hold and take before it is answered
  // Host header values answered (host:port, case-insensitive); empty: the listen address,
  // localhost, 127.0.0.1 and [::1], each with the bound port. Checked on servers without tokens
  // always (a page that rebinds a name to 127.0.0.1 must not reach them), and on others when set.
  std::vector<std::string> allowed_hosts;
  // Origins whose pages may call this server besides its own (scheme://host[:port]); a request
  // whose Origin is neither is refused (403). cors_origins are allowed too.
  std::vector<std::string> allowed_origins;
  // Addresses of proxies (nginx) whose X-Forwarded-For names the client: its address is then the
  // one the authentication throttle and the audit log use. Any other peer's X-Forwarded-For is ignored.
  std::vector<std::string> trusted_proxies;
  size_t request_threads = 8;               // for requests other than watches
  size_t max_watchers = 64;                 // SSE watchers at once, each holding a thread
  size_t max_requests_per_principal = 32;   // a principal's requests in progress (watches included)
  std::vector<std::string> cors_origins;    // empty: no CORS headers
  std::chrono::seconds heartbeat{15};  // a watch sends a comment line this often when idle
  std::string web_root;                // the pages' folder (web/web_assets.h); empty: no pages
};

class HttpGateway {
 public:
  // `ready` answers /readyz (store reachable, not draining); `metrics` (may be null) records each
  // request and serves /metrics.
  HttpGateway(StarrefServiceImpl* service, const Authenticator* auth, HttpOptions options,
              std::function<absl::Status()> ready, Metrics* metrics);
  ~HttpGateway();

  // Binds and starts serving on a thread of its own; the bound port.
  absl::StatusOr<int> Start();
  // Ends open watches (their clients reconnect), stops accepting, waits for the threads.
  void Stop();

 private:
  struct Route;
  class Watch;
  void AddRoutes();
  // A request's head: refused at once, or admitted with the function that answers it.
  HttpAdmission Admit(HttpRequest& req);
  // The client's address: the peer's, or what a trusted proxy forwarded.
  std::string ClientAddress(const HttpRequest& req) const;
  // The head's Host and Origin against what this server serves; the refusal, if any.
  absl::Status CheckHostAndOrigin(const HttpRequest& req) const;
  absl::Status ServeWatch(const Principal& who, const std::string& session_id, HttpResponse& res);
  absl::Status ServeAttitudeErrors(const Principal& who, const HttpRequest& req, HttpResponse& res);
  // A file of the pages (web/web_assets.h), with the headers that keep a page to this origin.
  absl::Status ServePageFile(const std::string& name, HttpResponse& res) const;
  void AddCors(const HttpRequest& req, HttpResponse& res) const;
  // A principal's requests in progress (RESOURCE_EXHAUSTED past the bound).
  absl::Status Enter(const std::string& who);
  void Leave(const std::string& who);

  StarrefServiceImpl* service_;
  const Authenticator* auth_;
  HttpOptions options_;
  std::function<absl::Status()> ready_;
  Metrics* metrics_;
  std::unique_ptr<HttpServer> server_;
  std::vector<Route> routes_;
  int port_ = 0;
  std::vector<std::string> hosts_;  // allowed Host values, lower case; empty: any
  bool tls_ = false;

  std::mutex mu_;
  std::map<std::string, size_t> requests_of_;
  size_t watchers_ = 0;
  std::atomic<bool> stopping_{false};
};

}  // namespace starref

#endif  // STARREF_SERVER_HTTP_GATEWAY_H_
