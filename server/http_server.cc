#include "server/http_server.h"

#include <sys/socket.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <thread>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"

namespace starref {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;

namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// %XX sequences decoded; a '%' that starts none stays as it is.
std::string PercentDecode(absl::string_view text, bool plus_is_space) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '%' && i + 2 < text.size() && HexValue(text[i + 1]) >= 0 && HexValue(text[i + 2]) >= 0) {
      out.push_back(static_cast<char>(HexValue(text[i + 1]) * 16 + HexValue(text[i + 2])));
      i += 2;
    } else if (c == '+' && plus_is_space) {
      out.push_back(' ');
    } else {
      out.push_back(c);
    }
  }
  return out;
}

// A fixed set of threads taking tasks in order.
class WorkerPool {
 public:
  explicit WorkerPool(size_t threads) {
    for (size_t i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
  }
  ~WorkerPool() { Stop(); }
  void Post(std::function<void()> task) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      tasks_.push_back(std::move(task));
    }
    wake_.notify_one();
  }
  // Runs what was posted, then ends the threads.
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
    threads_.clear();
  }

 private:
  void Run() {
    for (;;) {
      std::function<void()> task;
      {
        std::unique_lock<std::mutex> lock(mu_);
        wake_.wait(lock, [this] { return stopping_ || !tasks_.empty(); });
        if (tasks_.empty()) return;
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
      task();
    }
  }
  std::mutex mu_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

class ConnectionBase {
 public:
  virtual ~ConnectionBase() = default;
  virtual void Begin() = 0;
  virtual void Shutdown() = 0;
};

}  // namespace

std::optional<std::string> HttpRequest::Header(absl::string_view name) const {
  for (const auto& [key, value] : headers) {
    if (absl::EqualsIgnoreCase(key, name)) return value;
  }
  return std::nullopt;
}

size_t HttpRequest::HeaderCount(absl::string_view name) const {
  size_t n = 0;
  for (const auto& [key, value] : headers) n += absl::EqualsIgnoreCase(key, name) ? 1 : 0;
  return n;
}

std::optional<std::string> HttpRequest::Param(absl::string_view name) const {
  for (absl::string_view pair : absl::StrSplit(query, '&', absl::SkipEmpty())) {
    const size_t eq = pair.find('=');
    if (PercentDecode(pair.substr(0, eq), true) != name) continue;
    return eq == absl::string_view::npos ? std::string() : PercentDecode(pair.substr(eq + 1), true);
  }
  return std::nullopt;
}

void HttpResponse::SetHeader(std::string name, std::string value) {
  for (auto& [key, v] : headers) {
    if (absl::EqualsIgnoreCase(key, name)) {
      v = std::move(value);
      return;
    }
  }
  headers.emplace_back(std::move(name), std::move(value));
}

struct HttpServer::Impl {
  Impl(Options o, Admit a, ErrorBody e, Closed c)
      : options(std::move(o)),
        admit(std::move(a)),
        error_body(std::move(e)),
        closed(std::move(c)),
        workers(std::max<size_t>(1, options.worker_threads)) {}

  void Accept();
  void Register(uint64_t id, std::weak_ptr<ConnectionBase> c) {
    std::lock_guard<std::mutex> lock(mu);
    connections[id] = std::move(c);
  }
  void Unregister(uint64_t id) {
    std::lock_guard<std::mutex> lock(mu);
    connections.erase(id);
  }

  // A refusal for too many connections is logged at most once a second.
  void LogRefused(const std::string& peer, size_t open) {
    const int64_t now_s = std::chrono::duration_cast<std::chrono::seconds>(
                              std::chrono::steady_clock::now().time_since_epoch()).count();
    if (closed && last_refusal_logged_s.exchange(now_s) != now_s) {
      closed(peer, absl::StrFormat("%d connections are open, this server's limit", open));
    }
  }

  // Declared in this order so that connections, which unregister themselves when destroyed (by
  // the workers' queue or the I/O context's), find the registry still there.
  Options options;
  Admit admit;
  ErrorBody error_body;
  Closed closed;
  std::mutex mu;
  std::map<uint64_t, std::weak_ptr<ConnectionBase>> connections;
  uint64_t next_id = 0;
  bool stopped = false;
  std::atomic<bool> stopping{false};
  std::atomic<int64_t> last_refusal_logged_s{-1};
  net::io_context ioc{2};
  // The I/O threads run until Stop, even when no operation is pending for a moment (a worker
  // between two pieces of a streamed answer, after the acceptor has closed).
  std::optional<net::executor_work_guard<net::io_context::executor_type>> keep_running;
  std::optional<net::ssl::context> tls;
  tcp::acceptor acceptor{ioc};
  std::vector<std::thread> io_threads;
  WorkerPool workers;
};

namespace {

template <class Transport>
class Connection : public ConnectionBase, public std::enable_shared_from_this<Connection<Transport>> {
 public:
  template <class... Args>
  Connection(HttpServer::Impl* server, uint64_t id, std::string remote_addr, int remote_port, Args&&... args)
      : server_(server),
        id_(id),
        remote_addr_(std::move(remote_addr)),
        remote_port_(remote_port),
        peer_(absl::StrFormat("%s:%d", remote_addr_, remote_port_)),
        stream_(std::forward<Args>(args)...) {}
  ~Connection() override { server_->Unregister(id_); }

  void Begin() override {
    deadline_ = std::chrono::steady_clock::now() + server_->options.limits.request_timeout;
    if constexpr (kTls) {
      Lowest().expires_at(deadline_);
      stream_.async_handshake(net::ssl::stream_base::server,
                              [self = this->shared_from_this()](beast::error_code ec) {
                                if (ec) return self->Close();
                                self->ReadHead();
                              });
    } else {
      ReadHead();
    }
  }

  void Shutdown() override {
    net::post(stream_.get_executor(), [self = this->shared_from_this()] { self->Close(); });
  }

 private:
  static constexpr bool kTls = !std::is_same_v<Transport, beast::tcp_stream>;

  beast::tcp_stream& Lowest() { return beast::get_lowest_layer(stream_); }

  // A kept-alive connection waits keep_alive for the first byte of its next request.
  void AwaitNextRequest() {
    deadline_ = std::chrono::steady_clock::now() + server_->options.limits.request_timeout;
    if (buffer_.size() > 0) return ReadHead();
    Lowest().expires_after(server_->options.limits.keep_alive);
    stream_.async_read_some(buffer_.prepare(4096),
                            [self = this->shared_from_this()](beast::error_code ec, size_t n) {
                              if (ec) return self->Close();
                              self->buffer_.commit(n);
                              self->ReadHead();
                            });
  }

  void ReadHead() {
    parser_.emplace();
    parser_->header_limit(static_cast<uint32_t>(server_->options.limits.max_header_bytes));
    parser_->body_limit(server_->options.limits.max_body_bytes);
    Lowest().expires_at(deadline_);
    http::async_read_header(stream_, buffer_, *parser_,
                            [self = this->shared_from_this()](beast::error_code ec, size_t) { self->OnHead(ec); });
  }

  void OnHead(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == net::error::eof || ec == net::error::operation_aborted ||
        ec == net::error::connection_reset) {
      return Close();
    }
    if (ec == beast::error::timeout) return TimedOut();
    if (ec == http::error::body_limit) {  // a declared Content-Length past the limit
      return Refuse(413, absl::StrFormat("the body is larger than %d bytes (--http-max-body-mb)",
                                         server_->options.limits.max_body_bytes));
    }
    if (ec == http::error::header_limit) {
      return Refuse(431, absl::StrFormat("the request line and header fields pass %d bytes, this server's limit",
                                         server_->options.limits.max_header_bytes));
    }
    if (ec) return Refuse(400, absl::StrFormat("the request could not be read: %s", ec.message()));
    const auto& head = parser_->get();
    HttpRequest req;
    size_t fields = 0;
    for (const auto& field : head) {
      ++fields;
      req.headers.emplace_back(std::string(field.name_string()), std::string(field.value()));
    }
    if (fields > server_->options.limits.max_header_fields) {
      return Refuse(431, absl::StrFormat("the request has %d header fields; this server takes at most %d", fields,
                                         server_->options.limits.max_header_fields));
    }
    req.method = std::string(head.method_string());
    req.target = std::string(head.target());
    req.version = static_cast<int>(head.version());
    const size_t q = req.target.find('?');
    req.path = PercentDecode(absl::string_view(req.target).substr(0, q), false);
    if (q != std::string::npos) req.query = req.target.substr(q + 1);
    req.remote_addr = remote_addr_;
    req.remote_port = remote_port_;
    req.body_expected = parser_->chunked() || parser_->content_length().value_or(0) > 0;
    // RFC 9112 section 3.2: a 1.1 request without exactly one Host is answered 400.
    if (req.version >= 11 && req.HeaderCount("Host") != 1) {
      return Refuse(400, req.HeaderCount("Host") == 0 ? "an HTTP/1.1 request needs a Host header field"
                                                      : "the request has more than one Host header field");
    }
    if (const boost::optional<uint64_t> length = parser_->content_length();
        length && *length > server_->options.limits.max_body_bytes) {
      return Refuse(413, absl::StrFormat("the body is larger than %d bytes (--http-max-body-mb)",
                                         server_->options.limits.max_body_bytes));
    }
    keep_alive_ = head.keep_alive();
    head_request_ = req.method == "HEAD";
    HttpAdmission admission = server_->admit(req);
    if (admission.answer) {
      if (req.body_expected) admission.answer->close = true;  // the body stays unread
      return Send(std::make_shared<HttpResponse>(std::move(*admission.answer)));
    }
    request_ = std::make_shared<HttpRequest>(std::move(req));
    serve_ = std::move(admission.serve);
    if (!request_->body_expected) return Dispatch();
    if (absl::EqualsIgnoreCase(request_->Header("Expect").value_or(""), "100-continue")) {
      auto cont = std::make_shared<http::response<http::empty_body>>(http::status::continue_, head.version());
      Lowest().expires_after(server_->options.limits.write_timeout);
      http::async_write(stream_, *cont, [self = this->shared_from_this(), cont](beast::error_code written, size_t) {
        if (written) return self->Close();
        self->ReadBody();
      });
      return;
    }
    ReadBody();
  }

  void ReadBody() {
    Lowest().expires_at(deadline_);
    http::async_read(stream_, buffer_, *parser_, [self = this->shared_from_this()](beast::error_code ec, size_t) {
      if (ec == beast::error::timeout) return self->TimedOut();
      if (ec == http::error::body_limit) {
        return self->Refuse(413, absl::StrFormat("the body is larger than %d bytes (--http-max-body-mb)",
                                                 self->server_->options.limits.max_body_bytes));
      }
      if (ec == http::error::end_of_stream || ec == net::error::eof || ec == net::error::connection_reset) {
        return self->Close();
      }
      if (ec) return self->Refuse(400, absl::StrFormat("the body could not be read: %s", ec.message()));
      self->request_->body = self->parser_->release().body();
      self->Dispatch();
    });
  }

  // The answer is made on a worker thread.
  void Dispatch() {
    Lowest().expires_never();
    server_->workers.Post([self = this->shared_from_this()] {
      auto res = std::make_shared<HttpResponse>();
      try {
        self->serve_(*self->request_, *res);
      } catch (...) {
        *res = self->server_->error_body(500, "the request failed inside the server");
      }
      self->serve_ = nullptr;
      if (res->stream) {
        self->Stream(res);
      } else {
        net::dispatch(self->stream_.get_executor(), [self, res] { self->Send(res); });
      }
    });
  }

  template <class Message>
  void SetFields(Message& msg, const HttpResponse& res, bool keep_alive) {
    for (const auto& [name, value] : res.headers) msg.set(name, value);
    if (!res.content_type.empty()) msg.set(http::field::content_type, res.content_type);
    msg.keep_alive(keep_alive);
  }

  bool KeepAlive(const HttpResponse& res) const { return keep_alive_ && !res.close && !server_->stopping; }

  // A whole answer, on the connection's strand.
  void Send(std::shared_ptr<HttpResponse> res) {
    auto msg = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(res->status), 11);
    const bool keep = KeepAlive(*res);
    SetFields(*msg, *res, keep);
    msg->body() = std::move(res->body);
    msg->prepare_payload();
    Lowest().expires_after(server_->options.limits.write_timeout);
    const auto written = [self = this->shared_from_this(), msg, res, keep](beast::error_code ec, size_t) {
      if (res->done) res->done(!ec);
      if (ec) return self->Close();
      if (!keep) return self->Linger();
      self->AwaitNextRequest();
    };
    if (head_request_) {
      auto serializer = std::make_shared<http::response_serializer<http::string_body>>(*msg);
      http::async_write_header(stream_, *serializer,
                               [written, serializer](beast::error_code ec, size_t n) { written(ec, n); });
    } else {
      http::async_write(stream_, *msg, written);
    }
  }

  // Starts an asynchronous write on the strand and waits for it here (a worker thread).
  template <class Start>
  beast::error_code WriteAndWait(Start start) {
    std::promise<beast::error_code> promise;
    std::future<beast::error_code> result = promise.get_future();
    net::dispatch(stream_.get_executor(), [this, &start, &promise] {
      Lowest().expires_after(server_->options.limits.write_timeout);
      start([&promise](beast::error_code ec, size_t) { promise.set_value(ec); });
    });
    return result.get();
  }

  // A streamed answer, chunk by chunk, on the worker thread that made it.
  void Stream(std::shared_ptr<HttpResponse> res) {
    auto msg = std::make_shared<http::response<http::empty_body>>(static_cast<http::status>(res->status), 11);
    const bool keep = KeepAlive(*res);
    SetFields(*msg, *res, keep);
    msg->chunked(true);
    http::response_serializer<http::empty_body> serializer(*msg);
    beast::error_code ec = WriteAndWait([&](auto done) { http::async_write_header(stream_, serializer, done); });
    bool more = true;
    std::string chunk;
    while (!ec && more && !head_request_) {
      chunk.clear();
      more = res->stream(chunk);
      if (!chunk.empty()) {
        ec = WriteAndWait([&](auto done) { net::async_write(stream_, http::make_chunk(net::buffer(chunk)), done); });
      }
    }
    if (!ec && !head_request_) {
      ec = WriteAndWait([&](auto done) { net::async_write(stream_, http::make_chunk_last(), done); });
    }
    if (res->done) res->done(!ec);
    net::dispatch(stream_.get_executor(), [self = this->shared_from_this(), ok = !ec, keep] {
      if (!ok) return self->Close();
      if (!keep) return self->Linger();
      self->AwaitNextRequest();
    });
  }

  // Answered by the server itself; the connection is closed after.
  void Refuse(int status, const std::string& message) {
    auto res = std::make_shared<HttpResponse>(server_->error_body(status, message));
    res->close = true;
    keep_alive_ = false;
    Send(res);
  }

  void TimedOut() {
    if (server_->closed) {
      server_->closed(peer_, absl::StrFormat("no whole request in %d s (--http-request-timeout-s)",
                                             server_->options.limits.request_timeout.count()));
    }
    Close();
  }

  // After a last answer: no more is sent, and what the client still sends (a body refused unread)
  // is read and dropped for a moment, so that it reads the answer instead of a reset.
  void Linger() {
    beast::error_code ignored;
    Lowest().socket().shutdown(tcp::socket::shutdown_send, ignored);
    Lowest().expires_after(std::chrono::seconds(2));
    max_dropped_ = server_->options.limits.max_body_bytes + (1 << 20);
    scratch_ = std::make_unique<char[]>(kScratchBytes);
    DropSome();
  }
  void DropSome() {
    Lowest().async_read_some(net::buffer(scratch_.get(), kScratchBytes),
                             [self = this->shared_from_this()](beast::error_code ec, size_t n) {
                               self->dropped_ += n;
                               if (ec || self->dropped_ > self->max_dropped_) return self->Close();
                               self->DropSome();
                             });
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    beast::error_code ignored;
    if constexpr (kTls) {
      // No close_notify exchange: a peer that stalls it must not hold the connection.
      Lowest().socket().shutdown(tcp::socket::shutdown_both, ignored);
    } else {
      Lowest().socket().shutdown(tcp::socket::shutdown_send, ignored);
    }
    Lowest().close();
  }

  HttpServer::Impl* server_;
  const uint64_t id_;
  const std::string remote_addr_;
  const int remote_port_;
  const std::string peer_;
  Transport stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::chrono::steady_clock::time_point deadline_;
  std::shared_ptr<HttpRequest> request_;
  std::function<void(HttpRequest&, HttpResponse&)> serve_;
  bool keep_alive_ = false;
  bool head_request_ = false;
  bool closed_ = false;
  static constexpr size_t kScratchBytes = 16 << 10;
  std::unique_ptr<char[]> scratch_;
  size_t dropped_ = 0, max_dropped_ = 0;  // at most a body just past the limit, for 2 s
};

}  // namespace

void HttpServer::Impl::Accept() {
  acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
    if (ec) {
      if (!stopping && acceptor.is_open()) Accept();
      return;
    }
    beast::error_code endpoint_error;
    const tcp::endpoint remote = socket.remote_endpoint(endpoint_error);
    uint64_t id = 0;
    size_t open = 0;
    {
      std::lock_guard<std::mutex> lock(mu);
      id = ++next_id;
      open = connections.size();
    }
    if (endpoint_error || stopping || open >= options.limits.max_connections) {
      if (!endpoint_error && open >= options.limits.max_connections) {
        LogRefused(absl::StrFormat("%s:%d", remote.address().to_string(), remote.port()), open);
      }
      beast::error_code ignored;
      socket.close(ignored);
    } else {
      std::shared_ptr<ConnectionBase> c;
      if (tls) {
        c = std::make_shared<Connection<beast::ssl_stream<beast::tcp_stream>>>(
            this, id, remote.address().to_string(), remote.port(), std::move(socket), *tls);
      } else {
        c = std::make_shared<Connection<beast::tcp_stream>>(this, id, remote.address().to_string(), remote.port(),
                                                            std::move(socket));
      }
      Register(id, c);
      c->Begin();
    }
    if (!stopping) Accept();
  });
}

HttpServer::HttpServer(Options options, Admit admit, ErrorBody error_body, Closed closed)
    : impl_(std::make_unique<Impl>(std::move(options), std::move(admit), std::move(error_body), std::move(closed))) {}

HttpServer::~HttpServer() { Stop(); }

absl::StatusOr<int> HttpServer::Start() {
  Impl& s = *impl_;
  if (!s.options.tls_cert_path.empty()) {
    s.tls.emplace(net::ssl::context::tls_server);
    s.tls->set_options(net::ssl::context::default_workarounds | net::ssl::context::no_sslv2 |
                       net::ssl::context::no_sslv3 | net::ssl::context::no_tlsv1 | net::ssl::context::no_tlsv1_1);
    beast::error_code ec;
    s.tls->use_certificate_chain_file(s.options.tls_cert_path, ec);
    if (!ec) s.tls->use_private_key_file(s.options.tls_key_path, net::ssl::context::pem, ec);
    if (ec) {
      return absl::InvalidArgumentError(absl::StrFormat("cannot load the TLS certificate %s and key %s: %s",
                                                        s.options.tls_cert_path, s.options.tls_key_path, ec.message()));
    }
  }
  beast::error_code ec;
  net::ip::tcp::resolver resolver(s.ioc);
  const auto found = resolver.resolve(s.options.host, std::to_string(s.options.port), ec);
  if (ec || found.empty()) {
    return absl::UnavailableError(absl::StrFormat("%s:%d: cannot resolve the host: %s", s.options.host,
                                                  s.options.port, ec.message()));
  }
  const tcp::endpoint endpoint = found.begin()->endpoint();
  s.acceptor.open(endpoint.protocol(), ec);
  if (!ec) s.acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) s.acceptor.bind(endpoint, ec);
  if (!ec) s.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) {
    return absl::UnavailableError(
        absl::StrFormat("%s:%d: cannot listen there: %s", s.options.host, s.options.port, ec.message()));
  }
  const int port = s.acceptor.local_endpoint().port();
  s.Accept();
  s.keep_running.emplace(s.ioc.get_executor());
  for (int i = 0; i < 2; ++i) s.io_threads.emplace_back([&s] { s.ioc.run(); });
  return port;
}

void HttpServer::Stop() {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mu);
    if (s.stopped) return;
    s.stopped = true;
  }
  s.stopping = true;
  net::post(s.ioc, [&s] {
    beast::error_code ignored;
    s.acceptor.close(ignored);
  });
  // Answers being made finish (streamed ones end on the application's stopping flag) while the
  // I/O threads still write them; then every connection is closed.
  s.workers.Stop();
  std::vector<std::shared_ptr<ConnectionBase>> open;
  {
    std::lock_guard<std::mutex> lock(s.mu);
    for (auto& [id, weak] : s.connections) {
      if (std::shared_ptr<ConnectionBase> c = weak.lock()) open.push_back(std::move(c));
    }
  }
  for (auto& c : open) c->Shutdown();
  open.clear();
  s.keep_running.reset();
  s.ioc.stop();
  for (std::thread& t : s.io_threads) {
    if (t.joinable()) t.join();
  }
}

}  // namespace starref
