#include "server/reactors.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "proto/api_limits.h"
#include "proto/translation.h"
#include "server/metrics.h"
#include "server/request_bounds.h"

namespace starref {
namespace {

// Batches a stream may have in the commit queue, and responses it may hold, before it stops
// reading requests (flow control then holds the client).
constexpr size_t kMaxInFlightBatches = 64;
constexpr size_t kMaxQueuedResponses = 8;
// Batches whose ack may be held back while more wait to be handled (see AckLocked).
constexpr size_t kAckEvery = 32;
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
      ASSIGN_OR_RETURN(std::shared_ptr<FlightSession> session,
                       service_->Visible(*caller_, request.open().session_id()));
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
    RETURN_IF_ERROR(service_->AdmitBatch(*caller_, batch));
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++in_flight_;
      arrivals_.push_back(std::chrono::steady_clock::now());
    }
    const absl::Status submitted =
        session_->Submit(stream_id_, generation_, batch, send_references_,
                         [this](absl::StatusOr<BatchOutcome> outcome) { OnBatchDone(std::move(outcome)); });
    if (!submitted.ok()) {
      std::lock_guard<std::mutex> lock(mu_);
      --in_flight_;
      arrivals_.pop_back();
    }
    return submitted;
  }

  // From the commit queue's completion thread.
  void OnBatchDone(absl::StatusOr<BatchOutcome> outcome) {
    Locked lock(this);
    --in_flight_;
    // A session commits its batches in the order they came: the oldest arrival is this batch's.
    if (!arrivals_.empty()) {
      if (Metrics* m = Metrics::Installed()) {
        m->BatchAcknowledged(
            std::chrono::duration<double>(std::chrono::steady_clock::now() - arrivals_.front()).count());
      }
      arrivals_.pop_front();
    }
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
  std::deque<std::chrono::steady_clock::time_point> arrivals_;  // of the batches in flight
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

}  // namespace

grpc::Status ShuttingDown() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                      "starref-server is shutting down; reconnect and resume from the acknowledged sequence");
}

grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* NewStreamSamplesReactor(
    StarrefServiceImpl* service, absl::StatusOr<Principal> caller) {
  return new StreamSamplesReactor(service, std::move(caller));
}

}  // namespace starref
