#include "server/reactors.h"

#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "grpcpp/alarm.h"
#include "proto/translation.h"

namespace starref {
namespace {

// Pages of per-epoch errors. Past the server's deadline the next page is not sent; a client that
// stopped reading (its write never completes) is cancelled by an alarm shortly after, so it cannot
// hold the call, and the errors it copied, for as long as its connection lives.
class ErrorsReactor final : public grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse> {
 public:
  ErrorsReactor(grpc::CallbackServerContext* ctx, std::vector<EpochError> errors, TimeScale scale, size_t page,
                std::optional<std::chrono::steady_clock::time_point> deadline, double deadline_s)
      : errors_(std::move(errors)),
        scale_(scale),
        page_(page),
        deadline_(deadline),
        deadline_s_(deadline_s),
        watch_(std::make_shared<Watch>()) {
    if (deadline_) {
      watch_->ctx = ctx;
      alarm_.Set(std::chrono::system_clock::now() + (*deadline_ - std::chrono::steady_clock::now()) + kStuckGrace,
                 [watch = watch_](bool fired) {
                   std::lock_guard<std::mutex> lock(watch->mu);
                   if (!fired || watch->ctx == nullptr) return;
                   std::fprintf(stderr,
                                "starref-server: ListAttitudeErrors: client not reading past "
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

grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse>* NewAttitudeErrorsReactor(
    grpc::CallbackServerContext* ctx, std::vector<EpochError> errors, TimeScale scale, size_t page,
    std::optional<std::chrono::steady_clock::time_point> deadline, double deadline_s) {
  return new ErrorsReactor(ctx, std::move(errors), scale, page, deadline, deadline_s);
}

}  // namespace starref
