#include "server/service.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/checks.h"
#include "core/frames.h"
#include "core/retry_hint.h"
#include "core/rotation.h"
#include "core/samples.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/metrics.h"
#include "server/reactors.h"
#include "server/request_bounds.h"

namespace starref {
namespace {

grpc::ServerUnaryReactor* Done(grpc::CallbackServerContext* ctx, const absl::Status& status) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

// The gRPC face of a unary call: the caller from the call's token, then the call as it.
template <typename Request, typename Response>
grpc::ServerUnaryReactor* AsCaller(StarrefServiceImpl* service, grpc::CallbackServerContext* ctx, const Request& req,
                                   Response* resp,
                                   absl::Status (StarrefServiceImpl::*call)(const Principal&, const Request&,
                                                                            Response*)) {
  const absl::StatusOr<Principal> who = service->Caller(ctx);
  return Done(ctx, who.ok() ? (service->*call)(*who, req, resp) : who.status());
}

}  // namespace

size_t StarrefServiceImpl::Drain() {
  std::lock_guard<std::mutex> lock(calls_mu_);
  draining_ = true;
  // Under the lock: a call's OnDone unregisters first, so none is deleted while it is ended here.
  for (DrainableCall* call : open_calls_) call->EndForShutdown();
  return open_calls_.size();
}

bool StarrefServiceImpl::draining() const {
  std::lock_guard<std::mutex> lock(calls_mu_);
  return draining_;
}

bool StarrefServiceImpl::Register(DrainableCall* call) {
  std::lock_guard<std::mutex> lock(calls_mu_);
  if (draining_) return false;
  open_calls_.insert(call);
  return true;
}

void StarrefServiceImpl::Unregister(DrainableCall* call) {
  {
    std::lock_guard<std::mutex> lock(calls_mu_);
    open_calls_.erase(call);
  }
  calls_ended_.notify_all();
}

bool StarrefServiceImpl::WaitDrained(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(calls_mu_);
  return calls_ended_.wait_for(lock, timeout, [&] { return open_calls_.empty(); });
}

absl::Status StarrefServiceImpl::OpenCall(CallKind kind, const std::string& who) {
  const size_t limit =
      kind == CallKind::kStream ? limits_.max_streams_per_principal : limits_.max_watches_per_principal;
  std::lock_guard<std::mutex> lock(calls_mu_);
  size_t& open = calls_of_[{kind, who}];
  if (limit > 0 && open >= limit) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("principal %s has %d %s open, its limit (%s)", who, open,
                        kind == CallKind::kStream ? "sample streams" : "watches",
                        kind == CallKind::kStream ? "--max-streams-per-principal" : "--max-watches-per-principal"));
  }
  ++open;
  return absl::OkStatus();
}

void StarrefServiceImpl::CloseCall(CallKind kind, const std::string& who) {
  std::lock_guard<std::mutex> lock(calls_mu_);
  if (auto it = calls_of_.find({kind, who}); it != calls_of_.end() && --it->second == 0) calls_of_.erase(it);
}

absl::Status StarrefServiceImpl::TakeSamples(const std::string& who, size_t samples) {
  const std::optional<double> wait = rate_.Take(who, static_cast<double>(samples));
  if (!wait) return absl::OkStatus();
  if (std::isinf(*wait)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "a batch of %d samples is more than principal %s may send in a second (--max-samples-per-second %.0f)", samples,
        who, rate_.rate()));
  }
  return absl::ResourceExhaustedError(
      absl::StrFormat("principal %s is over its rate of %.0f samples/s (--max-samples-per-second)%s", who, rate_.rate(),
                      RetryInSuffix(*wait)));
}

std::optional<std::chrono::steady_clock::time_point> StarrefServiceImpl::DefaultDeadline() const {
  if (limits_.default_deadline_s <= 0) return std::nullopt;
  return std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                std::chrono::duration<double>(limits_.default_deadline_s));
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // absl::StatusCode and grpc::StatusCode share their numbering.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

absl::StatusOr<Principal> StarrefServiceImpl::Caller(const grpc::CallbackServerContext* ctx) const {
  std::optional<absl::string_view> authorization;
  const auto& metadata = ctx->client_metadata();
  if (auto it = metadata.find("authorization"); it != metadata.end()) {
    authorization = absl::string_view(it->second.data(), it->second.size());
  }
  return Authenticate(PeerAddress(ctx->peer()), authorization, absl::StrCat("gRPC ", ctx->peer()));
}

absl::StatusOr<Principal> StarrefServiceImpl::Authenticate(absl::string_view address,
                                                           std::optional<absl::string_view> authorization,
                                                           std::string peer) const {
  absl::StatusOr<Principal> who = throttle_.Authenticate(address, authorization);
  if (who.ok()) who->peer = std::move(peer);
  return who;
}

namespace {

// One line for every call that changes a session, done or refused: who, from where, which one.
void Audit(const Principal& who, absl::string_view action, absl::string_view session_id, absl::string_view detail,
           const absl::Status& outcome) {
  std::fprintf(stderr, "starref-server: audit: %s session %s%s by %s from %s: %s\n", std::string(action).c_str(),
               session_id.empty() ? "(none)" : Excerpt(session_id).c_str(), std::string(detail).c_str(),
               Excerpt(who.name).c_str(), who.peer.empty() ? "(in process)" : Excerpt(who.peer).c_str(),
               outcome.ok() ? "done" : absl::StatusCodeToString(outcome.code()).c_str());
}

}  // namespace

absl::StatusOr<std::shared_ptr<FlightSession>> StarrefServiceImpl::Visible(const Principal& who,
                                                                           const std::string& id) const {
  RETURN_IF_ERROR(CheckName("session_id", id));
  ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, registry_->Get(id));
  if (!CanSee(who, session->config())) {
    return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
  }
  return session;
}

absl::Status StarrefServiceImpl::CreateSessionAs(const Principal& who, const v1::CreateSessionRequest& req,
                                                 v1::CreateSessionResponse* resp) {
  const absl::Status created = [&]() -> absl::Status {
    RETURN_IF_ERROR(CheckCanCreate(who));
    RETURN_IF_ERROR(CheckBounds(req));
    v1::SessionConfig config = req.config();
    config.set_owner(who.name);
    config.set_created_utc(absl::FormatTime("%Y-%m-%dT%H:%M:%E3SZ", absl::Now(), absl::UTCTimeZone()));
    ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session,
                     registry_->Create(config, limits_.max_sessions_per_principal, req.request_id()));
    *resp->mutable_session() = session->Describe();
    return absl::OkStatus();
  }();
  Audit(who, "create", created.ok() ? resp->session().session_id() : "",
        absl::StrFormat(" (flight_id \"%s\", readers [%s])", Excerpt(req.config().flight_id()),
                        Excerpt(absl::StrJoin(req.config().readers(), ", "))),
        created);
  return created;
}

absl::Status StarrefServiceImpl::GetSessionAs(const Principal& who, const v1::GetSessionRequest& req,
                                              v1::GetSessionResponse* resp) {
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, Visible(who, req.session_id()));
  *resp->mutable_session() = session->Describe();
  return absl::OkStatus();
}

absl::Status StarrefServiceImpl::ListSessionsAs(const Principal& who, const v1::ListSessionsRequest& req,
                                                v1::ListSessionsResponse* resp) {
  RETURN_IF_ERROR(CheckBounds(req));
  const size_t page = req.page_size() == 0 ? 100 : std::min<size_t>(req.page_size(), 1000);
  // Only the sessions the caller may see; pages are filled from the registry's order, and end
  // early where the next session would take the page past kMaxListPageBytes.
  std::string token = req.page_token();
  size_t page_bytes = 0;
  while (true) {
    ASSIGN_OR_RETURN(const std::vector<std::shared_ptr<FlightSession>> sessions, registry_->List(token, page + 1));
    for (const std::shared_ptr<FlightSession>& s : sessions) {
      token = s->id();
      if (!CanSee(who, s->config())) continue;
      v1::Session described = s->Describe();
      const size_t bytes = described.ByteSizeLong();
      if (static_cast<size_t>(resp->sessions_size()) == page ||
          (resp->sessions_size() > 0 && page_bytes + bytes > kMaxListPageBytes)) {
        resp->set_next_page_token(resp->sessions(resp->sessions_size() - 1).session_id());
        return absl::OkStatus();
      }
      page_bytes += bytes;
      *resp->add_sessions() = std::move(described);
    }
    if (sessions.size() <= page) break;
  }
  return absl::OkStatus();
}

absl::Status StarrefServiceImpl::DeleteSessionAs(const Principal& who, const v1::DeleteSessionRequest& req,
                                                 v1::DeleteSessionResponse*) {
  const absl::Status deleted = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, Visible(who, req.session_id()));
    RETURN_IF_ERROR(CheckCanDelete(who, session->config()));
    return registry_->Delete(req.session_id());
  }();
  Audit(who, "delete", req.session_id(), "", deleted);
  return deleted;
}

absl::Status StarrefServiceImpl::FinalizeSessionAs(const Principal& who, const v1::FinalizeSessionRequest& req,
                                                   v1::FinalizeSessionResponse* resp) {
  const absl::Status finalized = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, Visible(who, req.session_id()));
    RETURN_IF_ERROR(CheckCanWrite(who, session->config()));
    // Finalised already (here or by another server): its summary, without taking the lease.
    if (!session->finalized()) {
      ASSIGN_OR_RETURN(session, registry_->Lease(req.session_id()));
    }
    ASSIGN_OR_RETURN(*resp->mutable_summary(), session->Finalize());
    return absl::OkStatus();
  }();
  Audit(who, "finalize", req.session_id(), "", finalized);
  return finalized;
}

absl::Status StarrefServiceImpl::GetSummaryAs(const Principal& who, const v1::GetSummaryRequest& req,
                                              v1::GetSummaryResponse* resp) {
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, Visible(who, req.session_id()));
  ASSIGN_OR_RETURN(*resp->mutable_summary(), session->Summary());
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* StarrefServiceImpl::CreateSession(grpc::CallbackServerContext* ctx,
                                                            const v1::CreateSessionRequest* req,
                                                            v1::CreateSessionResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::CreateSessionAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::GetSession(grpc::CallbackServerContext* ctx,
                                                         const v1::GetSessionRequest* req,
                                                         v1::GetSessionResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::GetSessionAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::ListSessions(grpc::CallbackServerContext* ctx,
                                                           const v1::ListSessionsRequest* req,
                                                           v1::ListSessionsResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::ListSessionsAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::DeleteSession(grpc::CallbackServerContext* ctx,
                                                            const v1::DeleteSessionRequest* req,
                                                            v1::DeleteSessionResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::DeleteSessionAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::FinalizeSession(grpc::CallbackServerContext* ctx,
                                                              const v1::FinalizeSessionRequest* req,
                                                              v1::FinalizeSessionResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::FinalizeSessionAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::GetSummary(grpc::CallbackServerContext* ctx,
                                                         const v1::GetSummaryRequest* req,
                                                         v1::GetSummaryResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::GetSummaryAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::ConvertReference(grpc::CallbackServerContext* ctx,
                                                               const v1::ConvertReferenceRequest* req,
                                                               v1::ConvertReferenceResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::ConvertReferenceAs);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::AppendBatch(grpc::CallbackServerContext* ctx,
                                                          const v1::AppendBatchRequest* req,
                                                          v1::AppendBatchResponse* resp) {
  return AsCaller(this, ctx, *req, resp, &StarrefServiceImpl::AppendBatchAs);
}

absl::Status StarrefServiceImpl::AdmitBatch(const Principal& who, const v1::SampleBatch& batch) {
  const size_t n = std::max(batch.ihdst().time_ns_size(), batch.ins().time_ns_size());
  if (n > limits_.max_batch_samples) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("batch %d has %d samples of one kind; the limit is %d (--max-batch-samples)", batch.sequence(),
                        n, limits_.max_batch_samples));
  }
  return TakeSamples(who.name, batch.ihdst().time_ns_size() + batch.ins().time_ns_size());
}

absl::Status StarrefServiceImpl::AppendBatchAs(const Principal& who, const v1::AppendBatchRequest& req,
                                               v1::AppendBatchResponse* resp) {
  RETURN_IF_ERROR(CheckBounds(req));
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> visible, Visible(who, req.session_id()));
  RETURN_IF_ERROR(CheckCanWrite(who, visible->config()));
  if (!req.has_batch()) return absl::InvalidArgumentError("batch is missing");
  RETURN_IF_ERROR(AdmitBatch(who, req.batch()));
  const auto arrived = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(const std::shared_ptr<FlightSession> session, registry_->Lease(visible->id()));
  // A stream of one batch: the lease is held while it is open, as for StreamSamples.
  session->StreamOpened();
  struct Closer {
    FlightSession* s;
    ~Closer() { s->StreamClosed(); }
  } closer{session.get()};
  const StreamAttachment attachment = session->Attach(req.stream_id());
  std::promise<absl::StatusOr<BatchOutcome>> done;
  std::future<absl::StatusOr<BatchOutcome>> outcome = done.get_future();
  RETURN_IF_ERROR(session->Submit(req.stream_id(), attachment.generation, req.batch(), false,
                                  [&done](absl::StatusOr<BatchOutcome> o) { done.set_value(std::move(o)); }));
  absl::StatusOr<BatchOutcome> o = outcome.get();
  RETURN_IF_ERROR(o.status());
  if (Metrics* m = Metrics::Installed()) {
    m->BatchAcknowledged(std::chrono::duration<double>(std::chrono::steady_clock::now() - arrived).count());
  }
  resp->mutable_ack()->set_highest_sequence(o->highest_sequence);
  if (o->estimate) *resp->mutable_estimate() = std::move(*o->estimate);
  return absl::OkStatus();
}

grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* StarrefServiceImpl::StreamSamples(
    grpc::CallbackServerContext* ctx) {
  return NewStreamSamplesReactor(this, Caller(ctx));
}

grpc::ServerWriteReactor<v1::RunningEstimate>* StarrefServiceImpl::WatchSession(grpc::CallbackServerContext* ctx,
                                                                                const v1::WatchSessionRequest* req) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  absl::StatusOr<std::shared_ptr<FlightSession>> session =
      who.ok() ? Visible(*who, req->session_id()) : absl::StatusOr<std::shared_ptr<FlightSession>>(who.status());
  using Failed = FailedWriteReactor<v1::RunningEstimate>;
  if (!session.ok()) return new Failed(ToGrpcStatus(session.status()));
  if (absl::Status s = OpenCall(CallKind::kWatch, who->name); !s.ok()) return new Failed(ToGrpcStatus(s));
  return NewWatchReactor(this, *session, who->name);
}

grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse>* StarrefServiceImpl::ListAttitudeErrors(
    grpc::CallbackServerContext* ctx, const v1::ListAttitudeErrorsRequest* req) {
  using Failed = FailedWriteReactor<v1::ListAttitudeErrorsResponse>;
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return new Failed(ToGrpcStatus(who.status()));
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (!session.ok()) return new Failed(ToGrpcStatus(session.status()));
  absl::StatusOr<std::vector<EpochError>> errors = (*session)->AttitudeErrors();
  if (!errors.ok()) return new Failed(ToGrpcStatus(errors.status()));
  // A larger page_size is read as the largest (a page must fit a default client's 4 MiB).
  const size_t page = req->page_size() == 0 ? 10000 : std::min<size_t>(req->page_size(), kMaxErrorsPerPage);
  return NewAttitudeErrorsReactor(ctx, KeepEvenlySpaced(std::move(*errors), req->max_points()),
                                  (*session)->time_scale(), page, DefaultDeadline(), limits_.default_deadline_s);
}

absl::Status StarrefServiceImpl::ConvertReferenceAs(const Principal&, const v1::ConvertReferenceRequest& request,
                                                    v1::ConvertReferenceResponse* resp) {
  const v1::ConvertReferenceRequest* req = &request;
  const std::optional<std::chrono::steady_clock::time_point> deadline = DefaultDeadline();
  const auto run = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(const TimeScale scale, TimeScaleFromProto(req->time_scale(), "time_scale"));
    ASSIGN_OR_RETURN(const FrameModel model, FrameModelFromProto(req->frame_model(), "frame_model"));
    RETURN_IF_ERROR(CheckBounds(req->earth_orientation(), "earth_orientation"));
    ASSIGN_OR_RETURN(const SessionEarthOrientation eo,
                     EarthOrientationFromProto(req->earth_orientation(), server_table_, "earth_orientation"));
    const int n = req->time_ns_size();
    const size_t max_samples = std::min(limits_.max_batch_samples, kMaxConvertSamples);
    if (static_cast<size_t>(n) > max_samples) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "time_ns has %d samples; the limit is %d a request (%s): split the conversion into several requests", n,
          max_samples, max_samples == kMaxConvertSamples ? "so that the answer fits in 4 MiB" : "--max-batch-samples"));
    }
    if (req->lat_deg_size() != n || req->lon_deg_size() != n || req->alt_m_size() != n) {
      return absl::InvalidArgumentError("lat_deg, lon_deg and alt_m need one value per time_ns");
    }
    const bool with_q = req->q_is_w_size() > 0;
    if (with_q &&
        (req->q_is_w_size() != n || req->q_is_x_size() != n || req->q_is_y_size() != n || req->q_is_z_size() != n)) {
      return absl::InvalidArgumentError("q_is_w..q_is_z need one value per time_ns, or none");
    }
    ReferenceConverter converter(model);
    const EarthOrientationProvider provider = eo.Provider();
    Warnings warnings;
    for (int i = 0; i < n; ++i) {
      if (i % 1024 == 1023 && deadline && std::chrono::steady_clock::now() > *deadline) {
        return absl::DeadlineExceededError(absl::StrFormat(
            "ConvertReference ran past the server's deadline of %g s (--default-deadline-s) at sample[%d] of %d",
            limits_.default_deadline_s, i, n));
      }
      const auto at = [i](const absl::Status& e) {
        return absl::Status(e.code(), absl::StrFormat("sample[%d].%s", i, e.message()));
      };
      absl::StatusOr<TaiTime> t = ToTai(scale, req->time_ns(i), &warnings);
      if (!t.ok())
        return absl::InvalidArgumentError(absl::StrFormat("sample[%d].time_ns: %s", i, t.status().message()));
      const std::optional<std::array<double, 4>> q_is =
          with_q ? std::optional(std::array<double, 4>{req->q_is_w(i), req->q_is_x(i), req->q_is_y(i), req->q_is_z(i)})
                 : std::nullopt;
      absl::StatusOr<ReferenceSample> sample =
          ReferenceSampleFromValues(*t, req->lat_deg(i), req->lon_deg(i), req->alt_m(i), q_is);
      if (!sample.ok()) return at(sample.status());
      absl::StatusOr<ReferenceAttitudes> a = ConvertReferenceSample(converter, provider, *sample, &warnings);
      if (!a.ok()) return a.status();
      resp->add_q_ni_w(a->q_ni.w());
      resp->add_q_ni_x(a->q_ni.x());
      resp->add_q_ni_y(a->q_ni.y());
      resp->add_q_ni_z(a->q_ni.z());
      if (a->q_ns) {
        const Eigen::Quaterniond& q_ns = *a->q_ns;
        resp->add_q_ns_w(q_ns.w());
        resp->add_q_ns_x(q_ns.x());
        resp->add_q_ns_y(q_ns.y());
        resp->add_q_ns_z(q_ns.z());
        const EulerZyx eu = EulerFromQuaternion(q_ns);
        resp->add_roll_deg(eu.roll * kRadToDeg);
        resp->add_pitch_deg(eu.pitch * kRadToDeg);
        resp->add_yaw_deg(eu.yaw * kRadToDeg);
      }
    }
    AddWarnings(warnings.list(), resp->mutable_warnings());
    return absl::OkStatus();
  };
  const absl::Status status = run();
  if (!status.ok()) resp->Clear();
  return status;
}

}  // namespace starref
