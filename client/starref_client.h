// starref_client.h — the C++ client library of starref.v1.StarrefService.
#ifndef STARREF_CLIENT_STARREF_CLIENT_H_
#define STARREF_CLIENT_STARREF_CLIENT_H_

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/grpcpp.h"
#include "starref/v1/starref.grpc.pb.h"

namespace starref {

namespace v1 = ::starref::v1;

class StarrefClient {
 public:
  // A client on an insecure channel to `address` (HOST:PORT).
  explicit StarrefClient(const std::string& address);

  absl::StatusOr<v1::Session> CreateSession(const v1::SessionConfig& config);
  absl::StatusOr<v1::Session> GetSession(const std::string& id);
  absl::StatusOr<v1::ListSessionsResponse> ListSessions(const std::string& page_token, uint32_t page_size);
  absl::Status DeleteSession(const std::string& id);
  absl::StatusOr<v1::AssessmentSummary> FinalizeSession(const std::string& id);
  absl::StatusOr<v1::AssessmentSummary> GetSummary(const std::string& id);
  absl::StatusOr<v1::ConvertReferenceResponse> ConvertReference(const v1::ConvertReferenceRequest& request);
  // Calls `page` for every page of the per-epoch errors.
  absl::Status ListAttitudeErrors(const std::string& id, const std::function<void(const v1::AttitudeErrorColumns&)>& page);

  // Streams the batches that `next_batch` returns (nullopt at the end) into session `id`. The
  // server's acknowledgement on open tells where to resume: batches it already holds are skipped.
  // `on_estimate` is called, from a reader thread, for every running estimate.
  using BatchSource = std::function<absl::StatusOr<std::optional<v1::SampleBatch>>()>;
  absl::Status StreamBatches(const std::string& id, const BatchSource& next_batch,
                             const std::function<void(const v1::RunningEstimate&)>& on_estimate,
                             bool send_references = false);

 private:
  std::unique_ptr<v1::StarrefService::Stub> stub_;
};

// grpc::Status → absl::Status (the codes share their numbering).
absl::Status FromGrpc(const grpc::Status& status);

}  // namespace starref

#endif  // STARREF_CLIENT_STARREF_CLIENT_H_
