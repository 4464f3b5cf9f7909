// metrics.h — the server's Prometheus metrics (GET /metrics): calls by method and code (the names
// go-grpc-prometheus made conventional), HTTP routes, samples ingested, batch-to-ack and commit
// latency, sessions by state, store size, lease takeovers and fenced writes, and the process's
// memory, CPU and file descriptors. No label carries a session, a flight or a principal: the
// number of series stays bounded whatever the traffic.
//
// Metrics are process-wide by nature and are counted deep inside (the commit queue, the
// registry): one instance is installed for the process and the counting sites reach it through
// Metrics::Installed(), which is null (nothing counted) until then.
#ifndef STARREF_SERVER_METRICS_H_
#define STARREF_SERVER_METRICS_H_

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "grpcpp/support/server_interceptor.h"

namespace prometheus {
class Registry;
class Counter;
class Gauge;
class Histogram;
template <typename T>
class Family;
}  // namespace prometheus

namespace starref {

class Metrics {
 public:
  Metrics();
  ~Metrics();

  // The instance the counting sites use (null: none).
  static Metrics* Installed();
  static void Install(Metrics* metrics);

  // Before each scrape: sets the gauges that are read rather than counted (sessions by state,
  // store size); the process metrics are read here.
  void SetScrapeHook(std::function<void(Metrics&)> hook);
  // The text exposition format (version 0.0.4).
  std::string Text();

  void GrpcStarted(const std::string& service, const std::string& method, const std::string& type);
  void GrpcHandled(const std::string& service, const std::string& method, const std::string& type,
                   absl::StatusCode code, double seconds);
  void ObserveRequest(const std::string& route, int http_status, double seconds);
  void SamplesIngested(size_t ihdst, size_t ins);
  void BatchAcknowledged(double seconds_since_received);
  void Committed(double seconds);
  void LeaseTakenOver();
  void WriteFenced();
  void EstimateRefined();
  // A failed authentication: missing, malformed, unknown_token, or throttled (auth_throttle.h).
  void AuthFailed(const std::string& cause);

  void SetSessions(const std::map<std::string, double>& by_state);
  void SetStoreBytes(double bytes);

  // Counts every call of the gRPC server it is given to (ServerBuilder::experimental()
  // .SetInterceptorCreators).
  std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> GrpcInterceptorFactory();

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>* grpc_started_;
  prometheus::Family<prometheus::Counter>* grpc_handled_;
  prometheus::Family<prometheus::Histogram>* grpc_seconds_;
  prometheus::Family<prometheus::Counter>* http_requests_;
  prometheus::Family<prometheus::Histogram>* http_seconds_;
  prometheus::Counter* ihdst_samples_;
  prometheus::Counter* ins_samples_;
  prometheus::Histogram* batch_ack_seconds_;
  prometheus::Histogram* commit_seconds_;
  prometheus::Counter* lease_takeovers_;
  prometheus::Counter* fenced_writes_;
  prometheus::Counter* refinements_;
  prometheus::Family<prometheus::Counter>* auth_failures_;
  prometheus::Family<prometheus::Gauge>* sessions_;
  prometheus::Gauge* store_bytes_;
  prometheus::Gauge* resident_bytes_;
  prometheus::Counter* cpu_seconds_;  // advanced at each scrape by the CPU time since the last
  double cpu_seconds_counted_ = 0;
  prometheus::Gauge* open_fds_;
  std::mutex hook_mu_;  // the hook, and one scrape at a time
  std::function<void(Metrics&)> hook_;
};

}  // namespace starref

#endif  // STARREF_SERVER_METRICS_H_
