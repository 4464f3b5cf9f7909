// http_server.h — HTTP/1.1 connections for the HTTP/JSON face, on Boost.Beast: the bounds a
// request meets before anything is held for it, and the threads that answer it.
//
// Everything a client can make the server hold before it is admitted is bounded: the request line
// and header fields together (header_limit, 431), their count (431), the body however it is
// framed (Content-Length or chunked, counted as it arrives; 413), the time a whole request may
// take (request_timeout), the connections at once. The application sees a request's head first
// (Admit, on an I/O thread: route, authentication, content type) and the body is read only if it
// says so; a refusal before the body closes the connection once answered.
//
// Reading and writing are asynchronous on two I/O threads, so a slow or idle connection holds no
// thread; answering (Serve) runs on a pool of worker threads, since a call may run an assessment
// and a streamed answer (server-sent events) holds its worker for as long as it streams. A write
// the client does not take within write_timeout ends the connection.
#ifndef STARREF_SERVER_HTTP_SERVER_H_
#define STARREF_SERVER_HTTP_SERVER_H_

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

struct HttpLimits {
  size_t max_header_bytes = 64 << 10;  // the request line and every field together
  size_t max_header_fields = 100;
  size_t max_body_bytes = 64 << 20;  // however the body is framed
  size_t max_connections = 1024;     // open at once; one past it is closed at once
  // A request (head and body) must arrive whole within this after its connection opened or its
  // last answer was sent; an idle kept-alive connection is closed after keep_alive.
  std::chrono::seconds request_timeout{60};
  std::chrono::seconds keep_alive{5};
  std::chrono::seconds write_timeout{10};
};

struct HttpRequest {
  std::string method;
  std::string target;  // as sent: path and query
  std::string path;    // percent-decoded, without the query
  std::string query;   // as sent, after '?'
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  std::string remote_addr;  // numeric
  int remote_port = 0;
  int version = 11;  // 10: HTTP/1.0, 11: HTTP/1.1
  bool body_expected = false;  // a Content-Length above 0 or a chunked body
  std::vector<std::string> matches;  // filled by the application's router: the path's groups

  // The first field of that name (case-insensitive), or nullopt.
  std::optional<std::string> Header(absl::string_view name) const;
  // How many fields of that name the head holds.
  size_t HeaderCount(absl::string_view name) const;
  // A query parameter, percent-decoded ('+' is a space), or nullopt.
  std::optional<std::string> Param(absl::string_view name) const;
};

struct HttpResponse {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string content_type;
  std::string body;
  // A streamed answer (chunked): called on a worker thread until it returns false; each call
  // appends the next piece to `chunk` (it may wait for one, and may append nothing). The piece of
  // the call that returns false is sent too, then the end.
  std::function<bool(std::string& chunk)> stream;
  // Called once when the answer is over: `delivered` false if the client went away or the server
  // stopped before its end.
  std::function<void(bool delivered)> done;
  bool close = false;  // close the connection after this answer

  void SetHeader(std::string name, std::string value);
};

// What the application makes of a request's head: an answer at once (the body, if any, unread),
// or the function that answers once the body is in.
struct HttpAdmission {
  std::optional<HttpResponse> answer;
  std::function<void(HttpRequest&, HttpResponse&)> serve;
};

class HttpServer {
 public:
  using Admit = std::function<HttpAdmission(HttpRequest& head)>;
  // What the server answers by itself (a head it cannot read, a body too large, a timeout): the
  // application's error body for that status and message.
  using ErrorBody = std::function<HttpResponse(int status, const std::string& message)>;
  // Told of each connection the server closes on its own, with why (for the log).
  using Closed = std::function<void(const std::string& peer, const std::string& why)>;

  struct Options {
    std::string host;  // numeric address or name to bind
    int port = 0;      // 0: any free port
    std::string tls_cert_path, tls_key_path;  // both set: HTTPS
    size_t worker_threads = 8;
    HttpLimits limits;
  };

  HttpServer(Options options, Admit admit, ErrorBody error_body, Closed closed);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds (listen backlog SOMAXCONN) and starts the threads; the bound port.
  absl::StatusOr<int> Start();
  // Stops accepting, closes every connection, waits for the threads. Streamed answers must end
  // on their own (the application's stopping flag) for this to return.
  void Stop();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace starref

#endif  // STARREF_SERVER_HTTP_SERVER_H_
