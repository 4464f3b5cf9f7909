#include "server/metrics.h"

#include <dirent.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <sstream>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "prometheus/counter.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "prometheus/text_serializer.h"

namespace starref {
namespace {

std::atomic<Metrics*> installed{nullptr};

// Call latencies from a tenth of a millisecond (an acknowledged batch) to minutes (a finalisation).
const prometheus::Histogram::BucketBoundaries& LatencyBuckets() {
  static const auto* buckets = new prometheus::Histogram::BucketBoundaries{
      0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 300};
  return *buckets;
}

std::string CodeName(absl::StatusCode code) {
  // go-grpc-prometheus's spelling: "OK", "InvalidArgument", …
  switch (code) {
    case absl::StatusCode::kOk: return "OK";
    case absl::StatusCode::kCancelled: return "Canceled";
    case absl::StatusCode::kUnknown: return "Unknown";
    case absl::StatusCode::kInvalidArgument: return "InvalidArgument";
    case absl::StatusCode::kDeadlineExceeded: return "DeadlineExceeded";
    case absl::StatusCode::kNotFound: return "NotFound";
    case absl::StatusCode::kAlreadyExists: return "AlreadyExists";
    case absl::StatusCode::kPermissionDenied: return "PermissionDenied";
    case absl::StatusCode::kResourceExhausted: return "ResourceExhausted";
    case absl::StatusCode::kFailedPrecondition: return "FailedPrecondition";
    case absl::StatusCode::kAborted: return "Aborted";
    case absl::StatusCode::kOutOfRange: return "OutOfRange";
    case absl::StatusCode::kUnimplemented: return "Unimplemented";
    case absl::StatusCode::kInternal: return "Internal";
    case absl::StatusCode::kUnavailable: return "Unavailable";
    case absl::StatusCode::kDataLoss: return "DataLoss";
    case absl::StatusCode::kUnauthenticated: return "Unauthenticated";
    default: return "Unknown";
  }
}

// The resident set, CPU seconds and open descriptors of this process, from /proc.
struct ProcessFigures {
  double resident_bytes = 0, cpu_seconds = 0, open_fds = 0;
};

ProcessFigures ReadProcess() {
  ProcessFigures f;
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (absl::StartsWith(line, "VmRSS:")) {
      std::vector<absl::string_view> parts = absl::StrSplit(line, ' ', absl::SkipEmpty());
      double kb = 0;
      if (parts.size() >= 2 && absl::SimpleAtod(parts[1], &kb)) f.resident_bytes = kb * 1024;
    }
  }
  std::ifstream stat("/proc/self/stat");
  std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  // Fields after the command name (which may hold spaces, in parentheses): utime is the 14th.
  if (const size_t close = text.rfind(')'); close != std::string::npos) {
    std::vector<absl::string_view> fields = absl::StrSplit(absl::string_view(text).substr(close + 2), ' ');
    double utime = 0, stime = 0;
    if (fields.size() > 12 && absl::SimpleAtod(fields[11], &utime) && absl::SimpleAtod(fields[12], &stime)) {
      f.cpu_seconds = (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
    }
  }
  if (DIR* dir = opendir("/proc/self/fd")) {
    while (dirent* e = readdir(dir)) f.open_fds += e->d_name[0] != '.' ? 1 : 0;
    closedir(dir);
    f.open_fds -= 1;  // the directory's own descriptor
  }
  return f;
}

class MetricsInterceptor final : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(grpc::experimental::ServerRpcInfo* info, Metrics* metrics) : metrics_(metrics) {
    const std::string full = info->method();  // "/starref.v1.StarrefService/CreateSession"
    const size_t slash = full.rfind('/');
    service_ = slash != std::string::npos && slash > 0 ? full.substr(1, slash - 1) : full;
    method_ = slash != std::string::npos ? full.substr(slash + 1) : full;
    switch (info->type()) {
      case grpc::experimental::ServerRpcInfo::Type::UNARY: type_ = "unary"; break;
      case grpc::experimental::ServerRpcInfo::Type::CLIENT_STREAMING: type_ = "client_stream"; break;
      case grpc::experimental::ServerRpcInfo::Type::SERVER_STREAMING: type_ = "server_stream"; break;
      default: type_ = "bidi_stream"; break;
    }
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    using Hook = grpc::experimental::InterceptionHookPoints;
    if (methods->QueryInterceptionHookPoint(Hook::POST_RECV_INITIAL_METADATA)) {
      start_ = std::chrono::steady_clock::now();
      metrics_->GrpcStarted(service_, method_, type_);
    }
    if (methods->QueryInterceptionHookPoint(Hook::PRE_SEND_STATUS)) {
      const grpc::Status s = methods->GetSendStatus();
      metrics_->GrpcHandled(service_, method_, type_, static_cast<absl::StatusCode>(s.error_code()),
                            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
    }
    methods->Proceed();
  }

 private:
  Metrics* metrics_;
  std::string service_, method_, type_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

class MetricsInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit MetricsInterceptorFactory(Metrics* metrics) : metrics_(metrics) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    return new MetricsInterceptor(info, metrics_);
  }

 private:
  Metrics* metrics_;
};

}  // namespace

Metrics::Metrics() : registry_(std::make_shared<prometheus::Registry>()) {
  prometheus::Registry& r = *registry_;
  grpc_started_ =
      &prometheus::BuildCounter().Name("grpc_server_started_total").Help("RPCs started on the server.").Register(r);
  grpc_handled_ = &prometheus::BuildCounter()
                       .Name("grpc_server_handled_total")
                       .Help("RPCs completed on the server, by status code.")
                       .Register(r);
  grpc_seconds_ = &prometheus::BuildHistogram()
                       .Name("grpc_server_handling_seconds")
                       .Help("Time from an RPC's start to its status, seconds.")
                       .Register(r);
  http_requests_ = &prometheus::BuildCounter()
                        .Name("http_requests_total")
                        .Help("HTTP requests answered, by route and status.")
                        .Register(r);
  http_seconds_ = &prometheus::BuildHistogram()
                       .Name("http_request_duration_seconds")
                       .Help("Time to answer an HTTP request, to its last byte (a watch: the whole watch), seconds.")
                       .Register(r);
  auto& samples = prometheus::BuildCounter()
                      .Name("starref_samples_ingested_total")
                      .Help("Samples acknowledged (durable and applied), by kind.")
                      .Register(r);
  ihdst_samples_ = &samples.Add({{"kind", "ihdst"}});
  ins_samples_ = &samples.Add({{"kind", "ins"}});
  batch_ack_seconds_ = &prometheus::BuildHistogram()
                            .Name("starref_batch_ack_seconds")
                            .Help("From a batch's arrival to its acknowledgement, seconds.")
                            .Register(r)
                            .Add({}, LatencyBuckets());
  commit_seconds_ = &prometheus::BuildHistogram()
                         .Name("starref_store_commit_seconds")
                         .Help("One group commit to the store, seconds.")
                         .Register(r)
                         .Add({}, LatencyBuckets());
  auth_failures_ = &prometheus::BuildCounter()
                        .Name("starref_auth_failures_total")
                        .Help("Calls refused for their authentication, by cause (missing, malformed, unknown_token, "
                              "throttled), on both faces.")
                        .Register(r);
  lease_takeovers_ = &prometheus::BuildCounter()
                          .Name("starref_lease_takeovers_total")
                          .Help("Sessions this server took over from another (shared store).")
                          .Register(r)
                          .Add({});
  fenced_writes_ = &prometheus::BuildCounter()
                        .Name("starref_fenced_writes_total")
                        .Help("Writes refused because another server had taken the session's lease.")
                        .Register(r)
                        .Add({});
  refinements_ = &prometheus::BuildCounter()
                      .Name("starref_estimate_refinements_total")
                      .Help("Full re-linearisations of a live session's estimate.")
                      .Register(r)
                      .Add({});
  sessions_ = &prometheus::BuildGauge().Name("starref_sessions").Help("Sessions held, by state.").Register(r);
  store_bytes_ = &prometheus::BuildGauge()
                      .Name("starref_store_bytes")
                      .Help("Size of the store on disk, bytes.")
                      .Register(r)
                      .Add({});
  resident_bytes_ = &prometheus::BuildGauge()
                         .Name("process_resident_memory_bytes")
                         .Help("Resident memory size in bytes.")
                         .Register(r)
                         .Add({});
  cpu_seconds_ = &prometheus::BuildCounter()
                      .Name("process_cpu_seconds_total")
                      .Help("Total user and system CPU time spent in seconds.")
                      .Register(r)
                      .Add({});
  open_fds_ =
      &prometheus::BuildGauge().Name("process_open_fds").Help("Number of open file descriptors.").Register(r).Add({});
}

Metrics::~Metrics() {
  Metrics* self = this;
  installed.compare_exchange_strong(self, nullptr);
}

Metrics* Metrics::Installed() { return installed.load(std::memory_order_acquire); }
void Metrics::Install(Metrics* metrics) { installed.store(metrics, std::memory_order_release); }

void Metrics::SetScrapeHook(std::function<void(Metrics&)> hook) {
  std::lock_guard<std::mutex> lock(hook_mu_);
  hook_ = std::move(hook);
}

std::string Metrics::Text() {
  std::lock_guard<std::mutex> lock(hook_mu_);  // one scrape at a time: the CPU counter's delta
  if (hook_) hook_(*this);
  const ProcessFigures p = ReadProcess();
  resident_bytes_->Set(p.resident_bytes);
  if (p.cpu_seconds > cpu_seconds_counted_) {
    cpu_seconds_->Increment(p.cpu_seconds - cpu_seconds_counted_);
    cpu_seconds_counted_ = p.cpu_seconds;
  }
  open_fds_->Set(p.open_fds);
  return prometheus::TextSerializer().Serialize(registry_->Collect());
}

void Metrics::GrpcStarted(const std::string& service, const std::string& method, const std::string& type) {
  grpc_started_->Add({{"grpc_service", service}, {"grpc_method", method}, {"grpc_type", type}}).Increment();
}

void Metrics::GrpcHandled(const std::string& service, const std::string& method, const std::string& type,
                          absl::StatusCode code, double seconds) {
  grpc_handled_
      ->Add({{"grpc_service", service}, {"grpc_method", method}, {"grpc_type", type}, {"grpc_code", CodeName(code)}})
      .Increment();
  grpc_seconds_->Add({{"grpc_service", service}, {"grpc_method", method}, {"grpc_type", type}}, LatencyBuckets())
      .Observe(seconds);
}

void Metrics::ObserveRequest(const std::string& route, int http_status, double seconds) {
  http_requests_->Add({{"route", route}, {"code", std::to_string(http_status)}}).Increment();
  http_seconds_->Add({{"route", route}}, LatencyBuckets()).Observe(seconds);
}

void Metrics::SamplesIngested(size_t ihdst, size_t ins) {
  ihdst_samples_->Increment(static_cast<double>(ihdst));
  ins_samples_->Increment(static_cast<double>(ins));
}

void Metrics::BatchAcknowledged(double seconds) { batch_ack_seconds_->Observe(seconds); }
void Metrics::Committed(double seconds) { commit_seconds_->Observe(seconds); }
void Metrics::LeaseTakenOver() { lease_takeovers_->Increment(); }
void Metrics::WriteFenced() { fenced_writes_->Increment(); }
void Metrics::EstimateRefined() { refinements_->Increment(); }
void Metrics::AuthFailed(const std::string& cause) { auth_failures_->Add({{"cause", cause}}).Increment(); }

void Metrics::SetSessions(const std::map<std::string, double>& by_state) {
  for (const auto& [state, n] : by_state) sessions_->Add({{"state", state}}).Set(n);
}

void Metrics::SetStoreBytes(double bytes) { store_bytes_->Set(bytes); }

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> Metrics::GrpcInterceptorFactory() {
  return std::make_unique<MetricsInterceptorFactory>(this);
}

}  // namespace starref
