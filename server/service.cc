#include "server/service.h"

#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include "absl/strings/str_format.h"
#include "grpcpp/alarm.h"
#include "core/frames.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/request_bounds.h"

namespace starref {
namespace {

grpc::ServerUnaryReactor* Done(grpc::CallbackServerContext* ctx, const absl::Status& status) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

// Batches a stream may have in the commit queue, and responses it may hold, before it stops
// reading requests (flow control then holds the client).
constexpr size_t kMaxInFlightBatches = 64;
constexpr size_t kMaxQueuedResponses = 8;
// Batches whose ack may be held back while more wait to be handled (see AckLocked).
constexpr size_t kAckEvery = 32;

grpc::Status ShuttingDown() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                      "starref-server is shutting down; reconnect and resume from the acknowledged sequence");
}

// Reads batches, hands each to the session (checked there, then committed and applied by the
// commit queue), and writes what comes back. The next read starts as soon as a message has
// arrived, before it is handled: gRPC receives and parses batch N+1 on one thread while batch N
// is handled on another. Messages are handled in order, by whichever thread is handling when
// they arrive (no hand-off, no wake-up). Finish waits until every message taken in has been
// handled and every batch handed over has come back, so the reactor outlives its callbacks.
class StreamSamplesReactor final : public grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>,
                                   public DrainableCall {
 public:
  StreamSamplesReactor(StarrefServiceImpl* service, absl::StatusOr<Principal> caller)
      : service_(service), caller_(std::move(caller)) {
    absl::Status refused = caller_.status();
    if (refused.ok()) {
      refused = service_->OpenCall(StarrefServiceImpl::CallKind::kStream, caller_->name);
      counted_ = refused.ok();
    }
    if (!refused.ok() || !service_->Register(this)) {
      Locked lock(this);
      reading_ = false;
      MaybeFinishLocked(refused.ok() ? ShuttingDown() : ToGrpcStatus(refused));
      return;
    }
    StartRead(&request_);
  }

  // Takes no more batches; those handed over are acknowledged first.
  void EndForShutdown() override {
    Locked lock(this);
    MaybeFinishLocked(ShuttingDown());
  }

  void OnReadDone(bool ok) override {
    Locked lock(this);
    reading_ = false;
    if (!ok) {  // the client has finished sending
      reads_done_ = true;
      MaybeFinishLocked(grpc::Status::OK);
      return;
    }
    if (pending_finish_) {  // ending (a failed commit, a cancel): what still arrives is not taken
      MaybeFinishLocked(*pending_finish_);
      return;
    }
    inbox_.push_back(std::move(request_));
    request_.Clear();
    MaybeReadLocked();
    if (handling_) return;  // the thread handling the one before takes this one along
    handling_ = true;       // no Finish while a message is handled (its callback needs this reactor)
    // The client's end of sending (an OK to finish with) still lets what it sent be handled.
    while (!inbox_.empty() && !(pending_finish_ && !pending_finish_->ok())) {
      const v1::StreamSamplesRequest request = std::move(inbox_.front());
      inbox_.pop_front();
      lock.unlock();
      const absl::Status status = Handle(request);
      lock.lock();
      if (!status.ok()) MaybeFinishLocked(ToGrpcStatus(status));
    }
    inbox_.clear();  // ended (drain, cancel, a failed commit, a bad message): what waits is not taken
    handling_ = false;
    FlushAckLocked();
    if (pending_finish_) {
      MaybeFinishLocked(*pending_finish_);
      return;
    }
    MaybeReadLocked();
  }

  void OnWriteDone(bool ok) override {
    Locked lock(this);
    writing_ = false;
    if (!ok || cancelled_) {
      if (!pending_finish_) pending_finish_ = grpc::Status(grpc::StatusCode::CANCELLED, "the client stopped reading");
      queue_.clear();
      MaybeFinishLocked(*pending_finish_);
      return;
    }
    queue_.pop_front();
    MaybeReadLocked();
    if (pending_finish_) MaybeFinishLocked(*pending_finish_);
  }

  // A cancelled call still needs its Finish: once no write and no batch is outstanding.
  void OnCancel() override {
    Locked lock(this);
    cancelled_ = true;
    if (!pending_finish_) pending_finish_ = grpc::Status::CANCELLED;
    if (!writing_) queue_.clear();
    MaybeFinishLocked(*pending_finish_);
  }

  void OnDone() override {
    service_->Unregister(this);
    if (counted_) service_->CloseCall(StarrefServiceImpl::CallKind::kStream, caller_->name);
    if (session_) session_->StreamClosed();
    // The thread that called Finish may still be leaving its critical section.
    { std::lock_guard<std::mutex> lock(mu_); }
    delete this;
  }

 private:
  absl::Status Handle(const v1::StreamSamplesRequest& request) {
    if (request.has_open()) {
      if (session_) return absl::FailedPreconditionError("StreamOpen sent twice on one stream");
      RETURN_IF_ERROR(CheckBounds(request.open()));
      ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, service_->Visible(*caller_, request.open().session_id()));
      RETURN_IF_ERROR(CheckCanWrite(*caller_, session->config()));
      ASSIGN_OR_RETURN(session_, service_->registry()->Lease(session->id()));
      session_->StreamOpened();
      send_references_ = request.open().send_references();
      stream_id_ = request.open().stream_id();
      const StreamAttachment attachment = session_->Attach(stream_id_);
      generation_ = attachment.generation;
      v1::StreamSamplesResponse ack;
      ack.mutable_ack()->set_highest_sequence(attachment.highest_sequence);
      Locked lock(this);
      EnqueueLocked(std::move(ack));
      return absl::OkStatus();
    }
    if (!request.has_batch()) return absl::InvalidArgumentError("request has neither open nor batch");
    if (!session_) return absl::FailedPreconditionError("send StreamOpen with the session_id before any batch");
    const v1::SampleBatch& batch = request.batch();
    const size_t n = std::max(batch.ihdst().time_ns_size(), batch.ins().time_ns_size());
    if (n > service_->limits().max_batch_samples) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "batch %d has %d samples of one kind; the limit is %d (--max-batch-samples)", batch.sequence(), n,
          service_->limits().max_batch_samples));
    }
    RETURN_IF_ERROR(service_->TakeSamples(caller_->name, batch.ihdst().time_ns_size() + batch.ins().time_ns_size()));
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++in_flight_;
    }
    const absl::Status submitted = session_->Submit(
        stream_id_, generation_, batch, send_references_,
        [this](absl::StatusOr<BatchOutcome> outcome) { OnBatchDone(std::move(outcome)); });
    if (!submitted.ok()) {
      std::lock_guard<std::mutex> lock(mu_);
      --in_flight_;
    }
    return submitted;
  }

  // From the commit queue's completion thread.
  void OnBatchDone(absl::StatusOr<BatchOutcome> outcome) {
    Locked lock(this);
    --in_flight_;
    if (!outcome.ok()) {
      MaybeFinishLocked(ToGrpcStatus(outcome.status()));
      return;
    }
    {
      AckLocked(outcome->highest_sequence);
      // What follows names batches: their ack goes first.
      if (!outcome->references.empty() || outcome->estimate) FlushAckLocked();
      for (v1::ReferenceColumns& part : outcome->references) {
        v1::StreamSamplesResponse r;
        *r.mutable_references() = std::move(part);
        EnqueueLocked(std::move(r));
      }
      if (outcome->estimate) {
        v1::StreamSamplesResponse r;
        *r.mutable_estimate() = std::move(*outcome->estimate);
        EnqueueLocked(std::move(r));
      }
    }
    MaybeReadLocked();
    if (pending_finish_) MaybeFinishLocked(*pending_finish_);
  }

  // Acks are cumulative. While more batches wait in the inbox, the ack is held back (for up to
  // kAckEvery batches, and never past the end of the handling that drains the inbox): under a
  // backlog one write then acknowledges many batches, while a live stream, with nothing waiting,
  // is acknowledged batch by batch. Each write costs a system call on the handling thread.
  void AckLocked(uint64_t highest) {
    held_ack_ = std::max(held_ack_.value_or(0), highest);
    if (!inbox_.empty() && ++held_batches_ < kAckEvery) return;
    FlushAckLocked();
  }

  // Queues the ack held back, if any; one still waiting behind the write in progress is raised,
  // not repeated.
  void FlushAckLocked() {
    if (!held_ack_) return;
    const uint64_t highest = *held_ack_;
    held_ack_.reset();
    held_batches_ = 0;
    if (queue_.size() > 1 && queue_.back().has_ack()) {
      queue_.back().mutable_ack()->set_highest_sequence(std::max(queue_.back().ack().highest_sequence(), highest));
      return;
    }
    v1::StreamSamplesResponse ack;
    ack.mutable_ack()->set_highest_sequence(highest);
    EnqueueLocked(std::move(ack));
  }

  // Written once the lock is let go (see Locked).
  void EnqueueLocked(v1::StreamSamplesResponse response) {
    if (finished_ || cancelled_) return;
    queue_.push_back(std::move(response));
  }

  // The reactor's lock. A response queued under it is written once it is let go: StartWrite may
  // send on the calling thread, and the thread that has read the next batch should not wait for
  // that. The front of the queue, once being written, is neither moved nor changed until
  // OnWriteDone (the queue is a deque, and an ack is raised in place only behind the front).
  class Locked {
   public:
    explicit Locked(StreamSamplesReactor* reactor) : reactor_(reactor), lock_(reactor->mu_) {}
    ~Locked() {
      if (lock_.owns_lock()) unlock();
    }
    Locked(const Locked&) = delete;
    Locked& operator=(const Locked&) = delete;

    void lock() { lock_.lock(); }
    void unlock() {
      StreamSamplesReactor& r = *reactor_;
      const v1::StreamSamplesResponse* next = nullptr;
      if (!r.writing_ && !r.queue_.empty() && !r.finished_) {
        r.writing_ = true;  // no Finish and no other write until OnWriteDone
        next = &r.queue_.front();
      }
      lock_.unlock();
      if (next != nullptr) r.StartWrite(next);
    }

   private:
    StreamSamplesReactor* reactor_;
    std::unique_lock<std::mutex> lock_;
  };

  // One read outstanding at most, none once the stream is ending or while it is full.
  void MaybeReadLocked() {
    if (reading_ || reads_done_ || pending_finish_ || finished_) return;
    if (in_flight_ + inbox_.size() >= kMaxInFlightBatches || queue_.size() >= kMaxQueuedResponses) return;
    reading_ = true;
    StartRead(&request_);
  }

  // Finishes once no batch is in the commit queue (its callback would outlive the reactor) and
  // every queued response is written (a write may not be outstanding at Finish). An outstanding
  // read is allowed: it ends with ok = false, and OnDone waits for it.
  void MaybeFinishLocked(const grpc::Status& status) {
    // A failure outranks the OK of a client that has finished sending: its last batches failed.
    if (!pending_finish_ || (pending_finish_->ok() && !status.ok())) pending_finish_ = status;
    FlushAckLocked();  // what was stored is acknowledged before the end
    if (!writing_ && !handling_ && queue_.empty() && in_flight_ == 0) FinishOnceLocked(*pending_finish_);
  }

  void FinishOnceLocked(const grpc::Status& status) {
    if (finished_) return;
    finished_ = true;
    Finish(status);
  }

  StarrefServiceImpl* service_;
  const absl::StatusOr<Principal> caller_;
  bool counted_ = false;  // against the principal's open streams
  std::shared_ptr<FlightSession> session_;
  std::string stream_id_;
  uint64_t generation_ = 0;
  bool send_references_ = false;
  v1::StreamSamplesRequest request_;  // the read in progress
  std::mutex mu_;
  std::deque<v1::StreamSamplesRequest> inbox_;  // read, waiting for the thread handling to take them
  std::deque<v1::StreamSamplesResponse> queue_;
  size_t in_flight_ = 0;
  std::optional<uint64_t> held_ack_;  // the highest batch done and not yet acknowledged
  size_t held_batches_ = 0;
  bool reading_ = true;  // the constructor's read
  bool writing_ = false, handling_ = false, reads_done_ = false, finished_ = false, cancelled_ = false;
  std::optional<grpc::Status> pending_finish_;
};

// Shared between a watch reactor and the session's watcher callback, so that a callback arriving
// after the reactor is gone finds it gone.
class WatchReactor final : public grpc::ServerWriteReactor<v1::RunningEstimate>, public DrainableCall {
 public:
  // `who` holds one of its watches (OpenCall) until OnDone.
  WatchReactor(StarrefServiceImpl* service, std::shared_ptr<FlightSession> session, std::string who)
      : service_(service), session_(std::move(session)), who_(std::move(who)) {
    state_ = std::make_shared<State>();
    state_->reactor = this;
    std::weak_ptr<State> weak = state_;
    // A finalised or deleted session calls back at once: its final estimate and the end.
    handle_ = session_->AddWatcher(
        [weak](const v1::RunningEstimate& e) {
          if (std::shared_ptr<State> s = weak.lock()) {
            std::lock_guard<std::mutex> lock(s->mu);
            if (s->reactor != nullptr) s->reactor->OfferLocked(e);
          }
        },
        [weak](const absl::Status& status) {
          if (std::shared_ptr<State> s = weak.lock()) {
            std::lock_guard<std::mutex> lock(s->mu);
            if (s->reactor != nullptr) s->reactor->EndLocked(ToGrpcStatus(status));
          }
        });
    if (absl::StatusOr<v1::RunningEstimate> latest = session_->Latest(); latest.ok()) {
      std::lock_guard<std::mutex> lock(state_->mu);
      OfferLocked(*latest);
    }
    if (!service_->Register(this)) EndForShutdown();
  }

  // After the newest estimate is written: a watcher that reconnects then misses nothing.
  void EndForShutdown() override {
    std::lock_guard<std::mutex> lock(state_->mu);
    EndLocked(ShuttingDown());
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(state_->mu);
    writing_ = false;
    if (!ok) {
      FinishOnceLocked(grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away"));
      return;
    }
    if (pending_) {
      current_ = std::move(*pending_);
      pending_.reset();
      writing_ = true;
      StartWrite(&current_);
    } else if (end_) {
      FinishOnceLocked(*end_);
    }
  }

  // A write in progress ends with ok = false, and OnWriteDone finishes.
  void OnCancel() override {
    std::lock_guard<std::mutex> lock(state_->mu);
    if (!writing_) FinishOnceLocked(grpc::Status::CANCELLED);
  }

  void OnDone() override {
    service_->Unregister(this);
    service_->CloseCall(StarrefServiceImpl::CallKind::kWatch, who_);
    session_->RemoveWatcher(handle_);
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      state_->reactor = nullptr;
    }
    delete this;
  }

 private:
  struct State {
    std::mutex mu;
    WatchReactor* reactor = nullptr;
  };

  // The newest estimate replaces any not yet written: never a queue. Once the watch is ending
  // nothing more is taken (the session's final estimate came before its end).
  void OfferLocked(const v1::RunningEstimate& e) {
    if (finished_ || end_) return;
    if (writing_) {
      pending_ = e;
      return;
    }
    current_ = e;
    writing_ = true;
    StartWrite(&current_);
  }

  // Ends once the estimate being written (and the one waiting) is out; the first end stands.
  void EndLocked(const grpc::Status& status) {
    if (end_) return;
    end_ = status;
    if (!writing_) FinishOnceLocked(status);
  }

  void FinishOnceLocked(const grpc::Status& status) {
    if (finished_) return;
    finished_ = true;
    Finish(status);
  }

  StarrefServiceImpl* service_;
  std::shared_ptr<FlightSession> session_;
  std::string who_;
  std::shared_ptr<State> state_;
  int handle_ = 0;
  v1::RunningEstimate current_;
  std::optional<v1::RunningEstimate> pending_;
  bool writing_ = false, finished_ = false;
  std::optional<grpc::Status> end_;  // how the watch ends, once the writes are out
};

// Pages of per-epoch errors. Past the server's deadline the next page is not sent; a client that
// stopped reading (its write never completes) is cancelled by an alarm shortly after, so it cannot
// hold the call, and the errors it copied, for as long as its connection lives.
class ErrorsReactor final : public grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse> {
 public:
  ErrorsReactor(grpc::CallbackServerContext* ctx, std::vector<EpochError> errors, TimeScale scale, size_t page,
                std::optional<std::chrono::steady_clock::time_point> deadline, double deadline_s)
      : errors_(std::move(errors)), scale_(scale), page_(page), deadline_(deadline), deadline_s_(deadline_s),
        watch_(std::make_shared<Watch>()) {
    if (deadline_) {
      watch_->ctx = ctx;
      alarm_.Set(std::chrono::system_clock::now() + (*deadline_ - std::chrono::steady_clock::now()) + kStuckGrace,
                 [watch = watch_](bool fired) {
                   std::lock_guard<std::mutex> lock(watch->mu);
                   if (!fired || watch->ctx == nullptr) return;
                   std::fprintf(stderr, "starref-server: ListAttitudeErrors: client not reading past "
                                        "--default-deadline-s; cancelled\n");
                   watch->ctx->TryCancel();
                 });
    }
    NextPage();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
      return;
    }
    NextPage();
  }
  void OnDone() override {
    {
      std::lock_guard<std::mutex> lock(watch_->mu);
      watch_->ctx = nullptr;  // the context ends with this call
    }
    delete this;
  }

 private:
  static constexpr std::chrono::seconds kStuckGrace{1};
  // What the alarm may still reach once the reactor is gone.
  struct Watch {
    std::mutex mu;
    grpc::CallbackServerContext* ctx = nullptr;
  };

  void NextPage() {
    if (next_ >= errors_.size() && sent_any_) {
      Finish(grpc::Status::OK);
      return;
    }
    if (deadline_ && std::chrono::steady_clock::now() > *deadline_) {
      Finish(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          absl::StrFormat("ListAttitudeErrors ran past the server's deadline of %g s "
                                          "(--default-deadline-s) after %d of %d epochs",
                                          deadline_s_, next_, errors_.size())));
      return;
    }
    response_.Clear();
    for (size_t end = std::min(errors_.size(), next_ + page_); next_ < end; ++next_) {
      AppendAttitudeError(errors_[next_], scale_, response_.mutable_errors());
    }
    sent_any_ = true;
    StartWrite(&response_);
  }

  std::vector<EpochError> errors_;
  TimeScale scale_;
  size_t page_, next_ = 0;
  bool sent_any_ = false;
  std::optional<std::chrono::steady_clock::time_point> deadline_;
  double deadline_s_;
  std::shared_ptr<Watch> watch_;
  grpc::Alarm alarm_;  // destroyed (so cancelled) with the reactor; its callback holds only watch_
  v1::ListAttitudeErrorsResponse response_;
};

}  // namespace

size_t StarrefServiceImpl::Drain() {
  std::lock_guard<std::mutex> lock(calls_mu_);
  draining_ = true;
  // Under the lock: a call's OnDone unregisters first, so none is deleted while it is ended here.
  for (DrainableCall* call : open_calls_) call->EndForShutdown();
  return open_calls_.size();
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
  const size_t limit = kind == CallKind::kStream ? limits_.max_streams_per_principal : limits_.max_watches_per_principal;
  std::lock_guard<std::mutex> lock(calls_mu_);
  size_t& open = calls_of_[{kind, who}];
  if (limit > 0 && open >= limit) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "principal %s has %d %s open, its limit (%s)", who, open,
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
        "a batch of %d samples is more than principal %s may send in a second (--max-samples-per-second %.0f)",
        samples, who, rate_.rate()));
  }
  return absl::ResourceExhaustedError(absl::StrFormat(
      "principal %s is over its rate of %.0f samples/s (--max-samples-per-second); retry in %.3f s", who,
      rate_.rate(), *wait));
}

std::optional<std::chrono::steady_clock::time_point> StarrefServiceImpl::DefaultDeadline() const {
  if (limits_.default_deadline_s <= 0) return std::nullopt;
  return std::chrono::steady_clock::now() +
         std::chrono::duration_cast<std::chrono::steady_clock::duration>(
             std::chrono::duration<double>(limits_.default_deadline_s));
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // absl::StatusCode and grpc::StatusCode share their numbering.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

absl::StatusOr<Principal> StarrefServiceImpl::Caller(const grpc::CallbackServerContext* ctx) const {
  if (auth_ == nullptr) return Principal{.name = "anonymous", .role = Role::kAdmin};
  std::optional<absl::string_view> authorization;
  const auto& metadata = ctx->client_metadata();
  if (auto it = metadata.find("authorization"); it != metadata.end()) {
    authorization = absl::string_view(it->second.data(), it->second.size());
  }
  return auth_->Authenticate(authorization);
}

absl::StatusOr<std::shared_ptr<FlightSession>> StarrefServiceImpl::Visible(const Principal& who,
                                                                           const std::string& id) const {
  RETURN_IF_ERROR(CheckName("session_id", id));
  ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session, registry_->Get(id));
  if (!CanSee(who, session->config())) {
    return absl::NotFoundError(absl::StrFormat("session_id = \"%s\"; no such session", id));
  }
  return session;
}

grpc::ServerUnaryReactor* StarrefServiceImpl::CreateSession(grpc::CallbackServerContext* ctx,
                                                            const v1::CreateSessionRequest* req,
                                                            v1::CreateSessionResponse* resp) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  if (absl::Status s = CheckCanCreate(*who); !s.ok()) return Done(ctx, s);
  if (absl::Status s = CheckBounds(*req); !s.ok()) return Done(ctx, s);
  v1::SessionConfig config = req->config();
  config.set_owner(who->name);
  absl::StatusOr<std::shared_ptr<FlightSession>> session =
      registry_->Create(config, limits_.max_sessions_per_principal, req->request_id());
  if (session.ok()) *resp->mutable_session() = (*session)->Describe();
  return Done(ctx, session.status());
}

grpc::ServerUnaryReactor* StarrefServiceImpl::GetSession(grpc::CallbackServerContext* ctx,
                                                         const v1::GetSessionRequest* req, v1::GetSessionResponse* resp) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (session.ok()) *resp->mutable_session() = (*session)->Describe();
  return Done(ctx, session.status());
}

grpc::ServerUnaryReactor* StarrefServiceImpl::ListSessions(grpc::CallbackServerContext* ctx,
                                                           const v1::ListSessionsRequest* req,
                                                           v1::ListSessionsResponse* resp) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  if (absl::Status s = CheckBounds(*req); !s.ok()) return Done(ctx, s);
  const size_t page = req->page_size() == 0 ? 100 : std::min<size_t>(req->page_size(), 1000);
  // Only the sessions the caller may see; pages are filled from the registry's order, and end
  // early where the next session would take the page past kMaxListPageBytes.
  std::string token = req->page_token();
  size_t page_bytes = 0;
  while (true) {
    const absl::StatusOr<std::vector<std::shared_ptr<FlightSession>>> listed = registry_->List(token, page + 1);
    if (!listed.ok()) return Done(ctx, listed.status());
    const std::vector<std::shared_ptr<FlightSession>>& sessions = *listed;
    for (const std::shared_ptr<FlightSession>& s : sessions) {
      token = s->id();
      if (!CanSee(*who, s->config())) continue;
      v1::Session described = s->Describe();
      const size_t bytes = described.ByteSizeLong();
      if (static_cast<size_t>(resp->sessions_size()) == page ||
          (resp->sessions_size() > 0 && page_bytes + bytes > kMaxListPageBytes)) {
        resp->set_next_page_token(resp->sessions(resp->sessions_size() - 1).session_id());
        return Done(ctx, absl::OkStatus());
      }
      page_bytes += bytes;
      *resp->add_sessions() = std::move(described);
    }
    if (sessions.size() <= page) break;
  }
  return Done(ctx, absl::OkStatus());
}

grpc::ServerUnaryReactor* StarrefServiceImpl::DeleteSession(grpc::CallbackServerContext* ctx,
                                                            const v1::DeleteSessionRequest* req,
                                                            v1::DeleteSessionResponse*) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (!session.ok()) return Done(ctx, session.status());
  if (absl::Status s = CheckCanDelete(*who, (*session)->config()); !s.ok()) return Done(ctx, s);
  return Done(ctx, registry_->Delete(req->session_id()));
}

grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* StarrefServiceImpl::StreamSamples(
    grpc::CallbackServerContext* ctx) {
  return new StreamSamplesReactor(this, Caller(ctx));
}

grpc::ServerWriteReactor<v1::RunningEstimate>* StarrefServiceImpl::WatchSession(grpc::CallbackServerContext* ctx,
                                                                                const v1::WatchSessionRequest* req) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  absl::StatusOr<std::shared_ptr<FlightSession>> session =
      who.ok() ? Visible(*who, req->session_id()) : absl::StatusOr<std::shared_ptr<FlightSession>>(who.status());
  class Failed final : public grpc::ServerWriteReactor<v1::RunningEstimate> {
   public:
    explicit Failed(const grpc::Status& s) { Finish(s); }
    void OnDone() override { delete this; }
  };
  if (!session.ok()) return new Failed(ToGrpcStatus(session.status()));
  if (absl::Status s = OpenCall(CallKind::kWatch, who->name); !s.ok()) return new Failed(ToGrpcStatus(s));
  return new WatchReactor(this, *session, who->name);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::FinalizeSession(grpc::CallbackServerContext* ctx,
                                                              const v1::FinalizeSessionRequest* req,
                                                              v1::FinalizeSessionResponse* resp) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (!session.ok()) return Done(ctx, session.status());
  if (absl::Status s = CheckCanWrite(*who, (*session)->config()); !s.ok()) return Done(ctx, s);
  // Finalised already (here or by another server): its summary, without taking the lease.
  if (!(*session)->finalized()) session = registry_->Lease(req->session_id());
  if (!session.ok()) return Done(ctx, session.status());
  absl::StatusOr<v1::AssessmentSummary> summary = (*session)->Finalize();
  if (summary.ok()) *resp->mutable_summary() = *summary;
  return Done(ctx, summary.status());
}

grpc::ServerUnaryReactor* StarrefServiceImpl::GetSummary(grpc::CallbackServerContext* ctx,
                                                         const v1::GetSummaryRequest* req, v1::GetSummaryResponse* resp) {
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return Done(ctx, who.status());
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (!session.ok()) return Done(ctx, session.status());
  absl::StatusOr<v1::AssessmentSummary> summary = (*session)->Summary();
  if (summary.ok()) *resp->mutable_summary() = *summary;
  return Done(ctx, summary.status());
}

grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse>* StarrefServiceImpl::ListAttitudeErrors(
    grpc::CallbackServerContext* ctx, const v1::ListAttitudeErrorsRequest* req) {
  class Failed final : public grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse> {
   public:
    explicit Failed(const grpc::Status& s) { Finish(s); }
    void OnDone() override { delete this; }
  };
  const absl::StatusOr<Principal> who = Caller(ctx);
  if (!who.ok()) return new Failed(ToGrpcStatus(who.status()));
  absl::StatusOr<std::shared_ptr<FlightSession>> session = Visible(*who, req->session_id());
  if (!session.ok()) return new Failed(ToGrpcStatus(session.status()));
  absl::StatusOr<std::vector<EpochError>> errors = (*session)->AttitudeErrors();
  if (!errors.ok()) return new Failed(ToGrpcStatus(errors.status()));
  // A larger page_size is read as the largest (a page must fit a default client's 4 MiB).
  const size_t page = req->page_size() == 0 ? 10000 : std::min<size_t>(req->page_size(), kMaxErrorsPerPage);
  return new ErrorsReactor(ctx, std::move(*errors), (*session)->time_scale(), page, DefaultDeadline(),
                           limits_.default_deadline_s);
}

grpc::ServerUnaryReactor* StarrefServiceImpl::ConvertReference(grpc::CallbackServerContext* ctx,
                                                               const v1::ConvertReferenceRequest* req,
                                                               v1::ConvertReferenceResponse* resp) {
  const std::optional<std::chrono::steady_clock::time_point> deadline = DefaultDeadline();
  const auto run = [&]() -> absl::Status {
    RETURN_IF_ERROR(Caller(ctx).status());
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
          max_samples,
          max_samples == kMaxConvertSamples ? "so that the answer fits in 4 MiB" : "--max-batch-samples"));
    }
    if (req->lat_deg_size() != n || req->lon_deg_size() != n || req->alt_m_size() != n) {
      return absl::InvalidArgumentError("lat_deg, lon_deg and alt_m need one value per time_ns");
    }
    const bool with_q = req->q_is_w_size() > 0;
    if (with_q && (req->q_is_w_size() != n || req->q_is_x_size() != n || req->q_is_y_size() != n || req->q_is_z_size() != n)) {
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
      const std::string at = absl::StrFormat("sample[%d]", i);
      absl::StatusOr<TaiTime> t = ToTai(scale, req->time_ns(i), &warnings);
      if (!t.ok()) return absl::InvalidArgumentError(absl::StrFormat("%s.time_ns: %s", at, t.status().message()));
      ASSIGN_OR_RETURN(const GeodeticPosition p, GeodeticFromDegrees(req->lat_deg(i), req->lon_deg(i), req->alt_m(i), at));
      ASSIGN_OR_RETURN(const EarthOrientation e, provider.At(*t, &warnings));
      const Eigen::Quaterniond q_ni = Canonical(converter.Qni(*t, p, e));
      resp->add_q_ni_w(q_ni.w());
      resp->add_q_ni_x(q_ni.x());
      resp->add_q_ni_y(q_ni.y());
      resp->add_q_ni_z(q_ni.z());
      if (with_q) {
        ASSIGN_OR_RETURN(const Eigen::Quaterniond q_is,
                         NormalizedUnitQuaternion(req->q_is_w(i), req->q_is_x(i), req->q_is_y(i), req->q_is_z(i), at + ".q_is"));
        const Eigen::Quaterniond q_ns = Canonical(q_ni * q_is);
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
  return Done(ctx, status);
}

}  // namespace starref
