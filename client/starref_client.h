// starref_client.h — the C++ client library of starref.v1.StarrefService.
//
// With a retry window (ClientOptions::retry_for) the client rides through server restarts and
// broken connections: a call that fails with UNAVAILABLE (or CANCELLED by a server shutting down,
// RESOURCE_EXHAUSTED by a rate limit that says when to retry, INTERNAL from a proxy that reset the
// stream when its upstream died) is tried again with backoff, and a sample stream reconnects,
// learns from the server's open acknowledgement which batches are stored, and resends the rest.
// Only acknowledged batches are forgotten, so nothing handed over is lost.
#ifndef STARREF_CLIENT_STARREF_CLIENT_H_
#define STARREF_CLIENT_STARREF_CLIENT_H_

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {

struct ClientOptions {
  // How long one outage may last: calls and streams are retried on UNAVAILABLE and CANCELLED until this long
  // has passed without progress (an answer, an acknowledgement). Zero: no retry.
  absl::Duration retry_for = absl::ZeroDuration();
  absl::Duration initial_backoff = absl::Milliseconds(100);
  absl::Duration max_backoff = absl::Seconds(2);
  // Told of every retry: the failure and the wait before the next try.
  std::function<void(absl::string_view call, const absl::Status& failure, absl::Duration wait)> on_retry;
  // Batches sent and not yet acknowledged that a stream keeps for resending; the source is not
  // read further while this many wait.
  size_t max_unacked_batches = 512;
  // TLS (grpc::SslCredentials) or, when null, plaintext.
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  // Sent as "authorization: Bearer TOKEN" with every call when not empty.
  std::string bearer_token;
  // Deadlines of one attempt of a unary call (and of reading the per-epoch errors), and of
  // FinalizeSession, which runs the whole assessment. Streams have none: a flight lasts hours.
  absl::Duration call_deadline = absl::Seconds(60);
  absl::Duration finalize_deadline = absl::Minutes(10);
  // How long one attempt to connect (TCP, TLS and the server's HTTP/2 SETTINGS) may take before it
  // counts as failed. A satellite link's round trip is 600 ms or more, and a handshake takes several.
  absl::Duration connect_timeout = absl::Seconds(20);
};

class StarrefClient {
 public:
  // A client of the server at `address` (HOST:PORT), over TLS when options.credentials is set.
  explicit StarrefClient(const std::string& address, ClientOptions options = {});

  // Sends a request id of its own and keeps it across retries: one session, however often retried.
  absl::StatusOr<v1::Session> CreateSession(const v1::SessionConfig& config);
  absl::StatusOr<v1::Session> GetSession(const std::string& id);
  absl::StatusOr<v1::ListSessionsResponse> ListSessions(const std::string& page_token, uint32_t page_size);
  absl::Status DeleteSession(const std::string& id);
  // Idempotent: a finalised session answers with its summary again.
  absl::StatusOr<v1::AssessmentSummary> FinalizeSession(const std::string& id);
  absl::StatusOr<v1::AssessmentSummary> GetSummary(const std::string& id);
  absl::StatusOr<v1::ConvertReferenceResponse> ConvertReference(const v1::ConvertReferenceRequest& request);
  // grpc.health.v1 Check of `service` ("" : the server as a whole): the status's name (SERVING,
  // NOT_SERVING, SERVICE_UNKNOWN, UNKNOWN). One attempt, never retried: it is a probe.
  absl::StatusOr<std::string> CheckHealth(const std::string& service);
  // Calls `page` for every page of the per-epoch errors (`max_points` > 0: at most that many,
  // evenly spaced, for display).
  absl::Status ListAttitudeErrors(const std::string& id,
                                  const std::function<void(const v1::AttitudeErrorColumns&)>& page,
                                  uint32_t max_points = 0);

  // Calls `on_estimate` for each running estimate of session `id`, the latest at once, until the
  // session is finalised (OK after a last estimate with `final` set) or deleted (NOT_FOUND). A
  // broken watch is taken up again within the retry window (a watch repeats the latest estimate,
  // which `on_estimate` may see twice).
  absl::Status WatchSession(const std::string& id, const std::function<void(const v1::RunningEstimate&)>& on_estimate);

  // Streams the batches that `next_batch` returns (nullopt at the end) into stream `stream_id` of
  // session `id`. Sequences must increase; batches the server already holds are skipped. Returns
  // once every batch is acknowledged (durable). `on_estimate` is called, from a reader thread, for
  // every running estimate.
  using BatchSource = std::function<absl::StatusOr<std::optional<v1::SampleBatch>>()>;
  absl::Status StreamBatches(const std::string& id, const BatchSource& next_batch,
                             const std::function<void(const v1::RunningEstimate&)>& on_estimate,
                             bool send_references = false, const std::string& stream_id = "");

 private:
  class SampleStream;
  void Authorize(grpc::ClientContext& ctx) const;
  // Runs `call` (one attempt, given a fresh context) until it succeeds, fails with another code
  // than UNAVAILABLE or CANCELLED, or the retry window closes.
  absl::Status WithRetry(absl::string_view name, const std::function<grpc::Status(grpc::ClientContext&)>& call,
                         std::optional<absl::Duration> deadline = std::nullopt);
  // Sleeps the backoff and waits for the channel; false once the window that began at
  // `last_progress` is over.
  bool BackOff(absl::string_view name, const absl::Status& failure, absl::Time last_progress, int attempt);

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::StarrefService::Stub> stub_;
};

// A fresh idempotency key for CreateSessionRequest.request_id (a random UUID).
std::string RandomRequestId();

// grpc::Status → absl::Status (the codes share their numbering).
absl::Status FromGrpc(const grpc::Status& status);

}  // namespace starref

#endif  // STARREF_CLIENT_STARREF_CLIENT_H_
