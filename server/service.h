// service.h — starref.v1.StarrefService on gRPC's callback API: validate → translate → call the
// session (the core) → translate. Streams keep at most a few responses queued: a client that does
// not read stops being read (flow control), and a watcher gets only the newest estimate.
#ifndef STARREF_SERVER_SERVICE_H_
#define STARREF_SERVER_SERVICE_H_

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "absl/status/status.h"
#include "grpcpp/grpcpp.h"
#include "server/access.h"
#include "server/auth_throttle.h"
#include "server/rate_limiter.h"
#include "server/session_registry.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {

struct ServiceLimits {
  size_t max_batch_samples = 100000;  // per stream kind, per batch (and per ConvertReference)
  // Per principal; 0: no limit.
  size_t max_sessions_per_principal = 0;
  size_t max_streams_per_principal = 0;
  size_t max_watches_per_principal = 0;
  double max_samples_per_second = 0;
  // Server-wide deadline for calls that end by themselves (all but sample streams and watches,
  // which last a flight); a client's shorter deadline still applies. 0: none.
  double default_deadline_s = 300;
};

grpc::Status ToGrpcStatus(const absl::Status& status);

// A long call (a sample stream, a watch) that shutdown ends early: with UNAVAILABLE, once what it
// holds is durable and acknowledged, so its client reconnects and resumes instead of being cut off.
class DrainableCall {
 public:
  virtual ~DrainableCall() = default;
  virtual void EndForShutdown() = 0;
};

class StarrefServiceImpl final : public v1::StarrefService::CallbackService {
 public:
  // `auth` null: open (every caller is an anonymous admin), as for in-process tests.
  StarrefServiceImpl(SessionRegistry* registry, ServiceLimits limits, const EopTable* server_table,
                     const Authenticator* auth = nullptr)
      : registry_(registry),
        limits_(limits),
        server_table_(server_table),
        throttle_(auth),
        rate_(limits.max_samples_per_second) {}

  grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* ctx, const v1::CreateSessionRequest* req,
                                          v1::CreateSessionResponse* resp) override;
  grpc::ServerUnaryReactor* GetSession(grpc::CallbackServerContext* ctx, const v1::GetSessionRequest* req,
                                       v1::GetSessionResponse* resp) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* ctx, const v1::ListSessionsRequest* req,
                                         v1::ListSessionsResponse* resp) override;
  grpc::ServerUnaryReactor* DeleteSession(grpc::CallbackServerContext* ctx, const v1::DeleteSessionRequest* req,
                                          v1::DeleteSessionResponse* resp) override;
  grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* StreamSamples(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerWriteReactor<v1::RunningEstimate>* WatchSession(grpc::CallbackServerContext* ctx,
                                                              const v1::WatchSessionRequest* req) override;
  grpc::ServerUnaryReactor* FinalizeSession(grpc::CallbackServerContext* ctx, const v1::FinalizeSessionRequest* req,
                                            v1::FinalizeSessionResponse* resp) override;
  grpc::ServerUnaryReactor* GetSummary(grpc::CallbackServerContext* ctx, const v1::GetSummaryRequest* req,
                                       v1::GetSummaryResponse* resp) override;
  grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse>* ListAttitudeErrors(
      grpc::CallbackServerContext* ctx, const v1::ListAttitudeErrorsRequest* req) override;
  grpc::ServerUnaryReactor* ConvertReference(grpc::CallbackServerContext* ctx, const v1::ConvertReferenceRequest* req,
                                             v1::ConvertReferenceResponse* resp) override;
  grpc::ServerUnaryReactor* AppendBatch(grpc::CallbackServerContext* ctx, const v1::AppendBatchRequest* req,
                                        v1::AppendBatchResponse* resp) override;

  // The unary calls as `who` (authenticated already): what every face of the service calls.
  absl::Status CreateSessionAs(const Principal& who, const v1::CreateSessionRequest& req,
                               v1::CreateSessionResponse* resp);
  absl::Status GetSessionAs(const Principal& who, const v1::GetSessionRequest& req, v1::GetSessionResponse* resp);
  absl::Status ListSessionsAs(const Principal& who, const v1::ListSessionsRequest& req, v1::ListSessionsResponse* resp);
  absl::Status DeleteSessionAs(const Principal& who, const v1::DeleteSessionRequest& req,
                               v1::DeleteSessionResponse* resp);
  absl::Status FinalizeSessionAs(const Principal& who, const v1::FinalizeSessionRequest& req,
                                 v1::FinalizeSessionResponse* resp);
  absl::Status GetSummaryAs(const Principal& who, const v1::GetSummaryRequest& req, v1::GetSummaryResponse* resp);
  absl::Status ConvertReferenceAs(const Principal& who, const v1::ConvertReferenceRequest& req,
                                  v1::ConvertReferenceResponse* resp);
  // Blocks until the batch is durable (or refused).
  absl::Status AppendBatchAs(const Principal& who, const v1::AppendBatchRequest& req, v1::AppendBatchResponse* resp);

  SessionRegistry* registry() const { return registry_; }

  // The caller, from its bearer token: UNAUTHENTICATED without a known one, RESOURCE_EXHAUSTED
  // from an address that failed too often (auth_throttle.h).
  absl::StatusOr<Principal> Caller(const grpc::CallbackServerContext* ctx) const;
  // The same for a call of another face from `address` (an IP address), `peer` for the audit log.
  absl::StatusOr<Principal> Authenticate(absl::string_view address, std::optional<absl::string_view> authorization,
                                         std::string peer) const;
  // The session `id` as `who` may see it: NOT_FOUND, exactly as for a missing one, otherwise.
  absl::StatusOr<std::shared_ptr<FlightSession>> Visible(const Principal& who, const std::string& id) const;
  const ServiceLimits& limits() const { return limits_; }

  // Ends every open stream and watch (before grpc::Server::Shutdown, whose deadline would cancel
  // them); calls that start afterwards are refused with UNAVAILABLE. Returns how many it ended.
  size_t Drain();
  // Until every call Drain ended has finished, or `timeout`; false on the timeout.
  bool WaitDrained(std::chrono::milliseconds timeout);
  // False once draining: the call should end at once.
  bool Register(DrainableCall* call);
  // Whether Drain has begun (health turns NOT_SERVING).
  bool draining() const;
  void Unregister(DrainableCall* call);

  // A sample stream (or a watch) of `who` opens — RESOURCE_EXHAUSTED past
  // --max-streams-per-principal (--max-watches-per-principal) — and closes.
  enum class CallKind { kStream, kWatch };
  absl::Status OpenCall(CallKind kind, const std::string& who);
  void CloseCall(CallKind kind, const std::string& who);
  // Counts `samples` against `who`'s rate: RESOURCE_EXHAUSTED with a retry hint when over it.
  absl::Status TakeSamples(const std::string& who, size_t samples);
  // A batch within --max-batch-samples, counted against its sender's rate (TakeSamples).
  absl::Status AdmitBatch(const Principal& who, const v1::SampleBatch& batch);
  // When a call that started now must end under --default-deadline-s (nullopt: no default).
  std::optional<std::chrono::steady_clock::time_point> DefaultDeadline() const;

 private:
  mutable std::mutex calls_mu_;
  std::condition_variable calls_ended_;
  std::set<DrainableCall*> open_calls_;
  std::map<std::pair<CallKind, std::string>, size_t> calls_of_;
  bool draining_ = false;
  SessionRegistry* registry_;
  ServiceLimits limits_;
  const EopTable* server_table_;
  // The tokens (null: open), behind one allowance per source address that both faces share.
  mutable AuthThrottle throttle_;
  RateLimiter rate_;
};

}  // namespace starref

#endif  // STARREF_SERVER_SERVICE_H_
