#include "client/starref_client.h"

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "core/retry_hint.h"
#include "core/status_macros.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace starref {
namespace {

// UNAVAILABLE: the server is away or draining. CANCELLED: this client never cancels a call it
// retries, so the server did (a call that reached it while it was shutting down).
// RESOURCE_EXHAUSTED "…; retry in 0.250 s": a rate limit, to be waited out.
std::optional<absl::Duration> RetryHint(const absl::Status& s) {
  if (s.code() != absl::StatusCode::kResourceExhausted) return std::nullopt;
  const std::optional<double> seconds = RetryHintSeconds(s.message());
  if (!seconds) return std::nullopt;
  return absl::Seconds(*seconds);
}

bool Retryable(const absl::Status& s) {
  // A proxy (nginx) whose upstream server died resets the HTTP/2 stream: a broken link, not an
  // answer of the server's.
  const bool reset = s.code() == absl::StatusCode::kInternal && absl::StartsWith(s.message(), "Received RST_STREAM");
  return s.code() == absl::StatusCode::kUnavailable || s.code() == absl::StatusCode::kCancelled || reset ||
         RetryHint(s).has_value();
}

}  // namespace

std::string RandomRequestId() {
  thread_local std::mt19937_64 rng(std::random_device{}());
  const uint64_t hi = rng(), lo = rng();
  // A version 4 UUID (RFC 9562): 122 random bits.
  return absl::StrFormat("%08x-%04x-4%03x-%04x-%012x", hi >> 32, (hi >> 16) & 0xffff, hi & 0xfff,
                         0x8000 | ((lo >> 48) & 0x3fff), lo & 0xffffffffffffULL);
}

absl::Status FromGrpc(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

StarrefClient::StarrefClient(const std::string& address, ClientOptions options) : options_(std::move(options)) {
  // gRPC's default receive limit (4 MiB) stands: the server keeps every response within it.
  grpc::ChannelArguments args;
  // A restarted server is found within 100 ms-1 s; gRPC's defaults (1 s growing to 120 s) would
  // leave a ground station waiting long after the server is back.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  // gRPC's C core takes the minimum reconnect backoff as the least time it gives one connection
  // attempt (MIN_CONNECT_TIMEOUT of its connection-backoff protocol): not the wait between attempts,
  // which starts at the initial backoff above. A refused connection still fails at once.
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS,
              static_cast<int>(std::clamp<int64_t>(absl::ToInt64Milliseconds(options_.connect_timeout), 100,
                                                   std::numeric_limits<int>::max())));
  // A link that dies silently (no reset) is noticed within 30 s; the server accepts pings every 10 s.
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 20000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10000);
  channel_ = grpc::CreateCustomChannel(
      address, options_.credentials ? options_.credentials : grpc::InsecureChannelCredentials(), args);
  stub_ = v1::StarrefService::NewStub(channel_);
}

void StarrefClient::Authorize(grpc::ClientContext& ctx) const {
  if (!options_.bearer_token.empty()) ctx.AddMetadata("authorization", "Bearer " + options_.bearer_token);
}

bool StarrefClient::BackOff(absl::string_view name, const absl::Status& failure, absl::Time last_progress,
                            int attempt) {
  const absl::Time give_up = last_progress + options_.retry_for;
  const absl::Time now = absl::Now();
  if (now >= give_up) return false;
  absl::Duration wait = options_.initial_backoff * (int64_t{1} << std::min(attempt, 16));
  wait = std::min(wait, options_.max_backoff);
  if (const std::optional<absl::Duration> hint = RetryHint(failure)) wait = std::max(wait, *hint);
  wait = std::min(wait, give_up - now);
  if (options_.on_retry) options_.on_retry(name, failure, wait);
  absl::SleepFor(wait);
  // Connecting is left to gRPC (its reconnect backoff is short, see the constructor); the next
  // attempt then fails at once if the server is still away.
  channel_->WaitForConnected(absl::ToChronoTime(give_up));
  return true;
}

absl::Status StarrefClient::WithRetry(absl::string_view name,
                                      const std::function<grpc::Status(grpc::ClientContext&)>& call,
                                      std::optional<absl::Duration> deadline) {
  const absl::Time start = absl::Now();
  for (int attempt = 0;; ++attempt) {
    grpc::ClientContext ctx;
    Authorize(ctx);
    ctx.set_deadline(absl::ToChronoTime(absl::Now() + deadline.value_or(options_.call_deadline)));
    const absl::Status s = FromGrpc(call(ctx));
    if (s.ok() || !Retryable(s) || !BackOff(name, s, start, attempt)) return s;
  }
}

absl::StatusOr<std::string> StarrefClient::CheckHealth(const std::string& service) {
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  grpc::ClientContext ctx;
  ctx.set_deadline(absl::ToChronoTime(absl::Now() + options_.call_deadline));
  RETURN_IF_ERROR(FromGrpc(grpc::health::v1::Health::NewStub(channel_)->Check(&ctx, req, &resp)));
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(resp.status());
}

absl::StatusOr<v1::Session> StarrefClient::CreateSession(const v1::SessionConfig& config) {
  v1::CreateSessionRequest req;
  *req.mutable_config() = config;
  // One request id for every attempt: a retry after an answer lost on the way gets the session
  // the first attempt made, not a second one.
  req.set_request_id(RandomRequestId());
  v1::CreateSessionResponse resp;
  RETURN_IF_ERROR(
      WithRetry("CreateSession", [&](grpc::ClientContext& ctx) { return stub_->CreateSession(&ctx, req, &resp); }));
  return resp.session();
}

absl::StatusOr<v1::Session> StarrefClient::GetSession(const std::string& id) {
  v1::GetSessionRequest req;
  req.set_session_id(id);
  v1::GetSessionResponse resp;
  RETURN_IF_ERROR(
      WithRetry("GetSession", [&](grpc::ClientContext& ctx) { return stub_->GetSession(&ctx, req, &resp); }));
  return resp.session();
}

absl::StatusOr<v1::ListSessionsResponse> StarrefClient::ListSessions(const std::string& page_token,
                                                                     uint32_t page_size) {
  v1::ListSessionsRequest req;
  req.set_page_token(page_token);
  req.set_page_size(page_size);
  v1::ListSessionsResponse resp;
  RETURN_IF_ERROR(
      WithRetry("ListSessions", [&](grpc::ClientContext& ctx) { return stub_->ListSessions(&ctx, req, &resp); }));
  return resp;
}

absl::Status StarrefClient::DeleteSession(const std::string& id) {
  v1::DeleteSessionRequest req;
  req.set_session_id(id);
  v1::DeleteSessionResponse resp;
  int attempts = 0;
  return WithRetry("DeleteSession", [&](grpc::ClientContext& ctx) {
    const grpc::Status s = stub_->DeleteSession(&ctx, req, &resp);
    // A retried delete that finds nothing: the lost answer was the first attempt's success.
    if (attempts++ > 0 && s.error_code() == grpc::StatusCode::NOT_FOUND) return grpc::Status::OK;
    return s;
  });
}

absl::StatusOr<v1::AssessmentSummary> StarrefClient::FinalizeSession(const std::string& id) {
  v1::FinalizeSessionRequest req;
  req.set_session_id(id);
  v1::FinalizeSessionResponse resp;
  RETURN_IF_ERROR(WithRetry(
      "FinalizeSession", [&](grpc::ClientContext& ctx) { return stub_->FinalizeSession(&ctx, req, &resp); },
      options_.finalize_deadline));
  return resp.summary();
}

absl::StatusOr<v1::AssessmentSummary> StarrefClient::GetSummary(const std::string& id) {
  v1::GetSummaryRequest req;
  req.set_session_id(id);
  v1::GetSummaryResponse resp;
  RETURN_IF_ERROR(
      WithRetry("GetSummary", [&](grpc::ClientContext& ctx) { return stub_->GetSummary(&ctx, req, &resp); }));
  return resp.summary();
}

absl::StatusOr<v1::ConvertReferenceResponse> StarrefClient::ConvertReference(
    const v1::ConvertReferenceRequest& request) {
  v1::ConvertReferenceResponse resp;
  RETURN_IF_ERROR(WithRetry("ConvertReference",
                            [&](grpc::ClientContext& ctx) { return stub_->ConvertReference(&ctx, request, &resp); }));
  return resp;
}

absl::Status StarrefClient::ListAttitudeErrors(const std::string& id,
                                               const std::function<void(const v1::AttitudeErrorColumns&)>& page,
                                               uint32_t max_points) {
  v1::ListAttitudeErrorsRequest req;
  req.set_session_id(id);
  req.set_max_points(max_points);
  size_t pages = 0;
  return WithRetry("ListAttitudeErrors", [&](grpc::ClientContext& ctx) {
    std::unique_ptr<grpc::ClientReader<v1::ListAttitudeErrorsResponse>> reader = stub_->ListAttitudeErrors(&ctx, req);
    v1::ListAttitudeErrorsResponse resp;
    while (reader->Read(&resp)) {
      page(resp.errors());
      ++pages;
    }
    const grpc::Status s = reader->Finish();
    // Pages already handed on cannot be taken back: a break after them is not retried.
    if (!s.ok() && pages > 0) {
      return grpc::Status(grpc::StatusCode::ABORTED,
                          absl::StrFormat("the error stream broke after %d pages: %s", pages, s.error_message()));
    }
    return s;
  });
}

absl::Status StarrefClient::WatchSession(const std::string& id,
                                         const std::function<void(const v1::RunningEstimate&)>& on_estimate) {
  v1::WatchSessionRequest req;
  req.set_session_id(id);
  absl::Time last_progress = absl::Now();
  for (int attempt = 0;; ++attempt) {
    grpc::ClientContext ctx;  // no deadline: a watch lasts as long as the flight
    Authorize(ctx);
    std::unique_ptr<grpc::ClientReader<v1::RunningEstimate>> reader = stub_->WatchSession(&ctx, req);
    v1::RunningEstimate estimate;
    while (reader->Read(&estimate)) {
      on_estimate(estimate);
      last_progress = absl::Now();
      attempt = 0;
    }
    const absl::Status s = FromGrpc(reader->Finish());
    if (s.ok() || !Retryable(s) || !BackOff("WatchSession", s, last_progress, attempt)) return s;
  }
}

// The batches of one stream across its connections: those sent and not yet acknowledged are kept
// and sent again on the next connection, after the server's open acknowledgement has said which
// of them it stored.
class StarrefClient::SampleStream {
 public:
  SampleStream(StarrefClient* client, const std::string& session_id, const std::string& stream_id, bool send_references,
               const std::function<void(const v1::RunningEstimate&)>& on_estimate)
      : client_(client), on_estimate_(on_estimate) {
    open_.mutable_open()->set_session_id(session_id);
    open_.mutable_open()->set_stream_id(stream_id);
    open_.mutable_open()->set_send_references(send_references);
  }

  struct Outcome {
    absl::Status status;
    bool from_source = false;  // the batch source failed: not a connection problem
  };

  // One connection: open, resend what is unacknowledged, go on with the source until it ends,
  // fails, or the connection breaks; returns when the stream has ended.
  Outcome Connect(const BatchSource& next_batch) {
    grpc::ClientContext ctx;
    client_->Authorize(ctx);
    std::unique_ptr<grpc::ClientReaderWriter<v1::StreamSamplesRequest, v1::StreamSamplesResponse>> stream =
        client_->stub_->StreamSamples(&ctx);
    v1::StreamSamplesResponse first;
    if (!stream->Write(open_) || !stream->Read(&first)) return {FromGrpc(stream->Finish())};
    if (!first.has_ack()) {
      ctx.TryCancel();
      stream->Finish();
      return {absl::InternalError("StreamSamples: the server's first answer is not an acknowledgement")};
    }
    std::vector<v1::StreamSamplesRequest> resend;
    {
      std::lock_guard<std::mutex> lock(mu_);
      AcknowledgeLocked(first.ack().highest_sequence());
      broken_ = false;
      resend.assign(unacked_.begin(), unacked_.end());
    }
    std::thread reader([&] {
      v1::StreamSamplesResponse resp;
      while (stream->Read(&resp)) {
        if (resp.has_ack()) {
          std::lock_guard<std::mutex> lock(mu_);
          AcknowledgeLocked(resp.ack().highest_sequence());
        } else if (resp.has_estimate() && on_estimate_) {
          on_estimate_(resp.estimate());
        }
      }
      std::lock_guard<std::mutex> lock(mu_);
      broken_ = true;
      room_.notify_all();
    });
    absl::Status source_status;
    bool connected = true;
    for (const v1::StreamSamplesRequest& req : resend) {
      if (!(connected = stream->Write(req))) break;
    }
    while (connected && !source_done_) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        room_.wait(lock, [&] { return broken_ || unacked_.size() < client_->options_.max_unacked_batches; });
        if (broken_) break;
      }
      absl::StatusOr<std::optional<v1::SampleBatch>> batch = next_batch();
      if (!batch.ok()) {
        source_status = batch.status();
        ctx.TryCancel();
        break;
      }
      if (!batch->has_value()) {
        source_done_ = true;
        break;
      }
      v1::StreamSamplesRequest req;
      *req.mutable_batch() = std::move(**batch);
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (req.batch().sequence() <= acked_) continue;  // the server holds it already
        unacked_.push_back(req);
      }
      connected = stream->Write(req);
    }
    // Ends the stream when the source is done; the server then acknowledges the rest and finishes.
    stream->WritesDone();
    reader.join();
    const absl::Status status = FromGrpc(stream->Finish());
    if (!source_status.ok()) return {source_status, true};
    if (!status.ok()) return {status};
    std::lock_guard<std::mutex> lock(mu_);
    if (!unacked_.empty()) {
      return {absl::DataLossError(absl::StrFormat(
          "StreamSamples: the server ended the stream with %d batches unacknowledged, the first of sequence %d",
          unacked_.size(), unacked_.front().batch().sequence()))};
    }
    if (!source_done_) return {absl::UnavailableError("StreamSamples: the stream ended before the flight did")};
    return {absl::OkStatus()};
  }

  absl::Time last_progress() const {
    std::lock_guard<std::mutex> lock(mu_);
    return last_progress_;
  }

 private:
  // Progress is an acknowledgement that moves on: a server that accepts connections but stores
  // nothing (a full disk) does not keep the retry window open.
  void AcknowledgeLocked(uint64_t highest) {
    if (highest <= acked_) return;
    acked_ = highest;
    while (!unacked_.empty() && unacked_.front().batch().sequence() <= acked_) unacked_.pop_front();
    last_progress_ = absl::Now();
    room_.notify_all();
  }

  StarrefClient* client_;
  const std::function<void(const v1::RunningEstimate&)>& on_estimate_;
  v1::StreamSamplesRequest open_;
  bool source_done_ = false;  // the writer's own
  mutable std::mutex mu_;
  std::condition_variable room_;
  std::deque<v1::StreamSamplesRequest> unacked_;  // in sequence order
  uint64_t acked_ = 0;
  bool broken_ = false;
  absl::Time last_progress_ = absl::Now();
};

absl::Status StarrefClient::StreamBatches(const std::string& id, const BatchSource& next_batch,
                                          const std::function<void(const v1::RunningEstimate&)>& on_estimate,
                                          bool send_references, const std::string& stream_id) {
  SampleStream stream(this, id, stream_id, send_references, on_estimate);
  absl::Time progress_seen = stream.last_progress();
  for (int attempt = 0;; ++attempt) {
    const SampleStream::Outcome outcome = stream.Connect(next_batch);
    if (outcome.status.ok() || outcome.from_source || !Retryable(outcome.status)) return outcome.status;
    const absl::Time progress = stream.last_progress();
    if (progress != progress_seen) attempt = 0;  // a new outage: the backoff starts short again
    progress_seen = progress;
    if (!BackOff("StreamSamples", outcome.status, progress, attempt)) return outcome.status;
  }
}

}  // namespace starref
