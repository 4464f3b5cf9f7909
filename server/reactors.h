// reactors.h — the service's long calls, one file each: the sample stream
// (stream_samples_reactor.cc), the watch (watch_reactor.cc) and the pages of attitude errors
// (attitude_errors_reactor.cc). StarrefServiceImpl (service.cc) checks the caller and the
// session, then hands the call to one of these.
#ifndef STARREF_SERVER_REACTORS_H_
#define STARREF_SERVER_REACTORS_H_

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/assessment.h"
#include "core/time.h"
#include "grpcpp/grpcpp.h"
#include "server/access.h"
#include "server/flight_session.h"
#include "server/service.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {

// What a stream or a watch ends with when the server stops: the client reconnects and resumes.
grpc::Status ShuttingDown();

// A write reactor that ends at once with `status` (a call refused before it started).
template <typename Response>
class FailedWriteReactor final : public grpc::ServerWriteReactor<Response> {
 public:
  explicit FailedWriteReactor(const grpc::Status& status) { this->Finish(status); }
  void OnDone() override { delete this; }
};

// A sample stream of `caller` (an error: refused once it opens).
grpc::ServerBidiReactor<v1::StreamSamplesRequest, v1::StreamSamplesResponse>* NewStreamSamplesReactor(
    StarrefServiceImpl* service, absl::StatusOr<Principal> caller);

// A watch of `session` by `who`, who holds one of its watches (OpenCall) until the call ends.
grpc::ServerWriteReactor<v1::RunningEstimate>* NewWatchReactor(StarrefServiceImpl* service,
                                                               std::shared_ptr<FlightSession> session, std::string who);

// `errors` in pages of `page` epochs, times in `scale`; cut off past `deadline` (nullopt: none),
// which is --default-deadline-s = `deadline_s` from the start.
grpc::ServerWriteReactor<v1::ListAttitudeErrorsResponse>* NewAttitudeErrorsReactor(
    grpc::CallbackServerContext* ctx, std::vector<EpochError> errors, TimeScale scale, size_t page,
    std::optional<std::chrono::steady_clock::time_point> deadline, double deadline_s);

}  // namespace starref

#endif  // STARREF_SERVER_REACTORS_H_
