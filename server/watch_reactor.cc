#include "server/reactors.h"

#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "proto/translation.h"

namespace starref {
namespace {

// Watch holds the reactor behind a shared State, so that a session's watcher callback arriving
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

}  // namespace

grpc::ServerWriteReactor<v1::RunningEstimate>* NewWatchReactor(StarrefServiceImpl* service,
                                                               std::shared_ptr<FlightSession> session,
                                                               std::string who) {
  return new WatchReactor(service, std::move(session), std::move(who));
}

}  // namespace starref
