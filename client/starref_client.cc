#include "client/starref_client.h"

#include <thread>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {

absl::Status FromGrpc(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

StarrefClient::StarrefClient(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  stub_ = v1::StarrefService::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
}

absl::StatusOr<v1::Session> StarrefClient::CreateSession(const v1::SessionConfig& config) {
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  *req.mutable_config() = config;
  v1::CreateSessionResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->CreateSession(&ctx, req, &resp)));
  return resp.session();
}

absl::StatusOr<v1::Session> StarrefClient::GetSession(const std::string& id) {
  grpc::ClientContext ctx;
  v1::GetSessionRequest req;
  req.set_session_id(id);
  v1::GetSessionResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->GetSession(&ctx, req, &resp)));
  return resp.session();
}

absl::StatusOr<v1::ListSessionsResponse> StarrefClient::ListSessions(const std::string& page_token, uint32_t page_size) {
  grpc::ClientContext ctx;
  v1::ListSessionsRequest req;
  req.set_page_token(page_token);
  req.set_page_size(page_size);
  v1::ListSessionsResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->ListSessions(&ctx, req, &resp)));
  return resp;
}

absl::Status StarrefClient::DeleteSession(const std::string& id) {
  grpc::ClientContext ctx;
  v1::DeleteSessionRequest req;
  req.set_session_id(id);
  v1::DeleteSessionResponse resp;
  return FromGrpc(stub_->DeleteSession(&ctx, req, &resp));
}

absl::StatusOr<v1::AssessmentSummary> StarrefClient::FinalizeSession(const std::string& id) {
  grpc::ClientContext ctx;
  v1::FinalizeSessionRequest req;
  req.set_session_id(id);
  v1::FinalizeSessionResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->FinalizeSession(&ctx, req, &resp)));
  return resp.summary();
}

absl::StatusOr<v1::AssessmentSummary> StarrefClient::GetSummary(const std::string& id) {
  grpc::ClientContext ctx;
  v1::GetSummaryRequest req;
  req.set_session_id(id);
  v1::GetSummaryResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->GetSummary(&ctx, req, &resp)));
  return resp.summary();
}

absl::StatusOr<v1::ConvertReferenceResponse> StarrefClient::ConvertReference(const v1::ConvertReferenceRequest& request) {
  grpc::ClientContext ctx;
  v1::ConvertReferenceResponse resp;
  RETURN_IF_ERROR(FromGrpc(stub_->ConvertReference(&ctx, request, &resp)));
  return resp;
}

absl::Status StarrefClient::ListAttitudeErrors(const std::string& id,
                                               const std::function<void(const v1::AttitudeErrorColumns&)>& page) {
  grpc::ClientContext ctx;
  v1::ListAttitudeErrorsRequest req;
  req.set_session_id(id);
  std::unique_ptr<grpc::ClientReader<v1::ListAttitudeErrorsResponse>> reader = stub_->ListAttitudeErrors(&ctx, req);
  v1::ListAttitudeErrorsResponse resp;
  while (reader->Read(&resp)) page(resp.errors());
  return FromGrpc(reader->Finish());
}

absl::Status StarrefClient::StreamBatches(const std::string& id, const BatchSource& next_batch,
                                          const std::function<void(const v1::RunningEstimate&)>& on_estimate,
                                          bool send_references) {
  grpc::ClientContext ctx;
  std::shared_ptr<grpc::ClientReaderWriter<v1::StreamSamplesRequest, v1::StreamSamplesResponse>> stream =
      stub_->StreamSamples(&ctx);
  v1::StreamSamplesRequest open;
  open.mutable_open()->set_session_id(id);
  open.mutable_open()->set_send_references(send_references);
  if (!stream->Write(open)) return FromGrpc(stream->Finish());
  v1::StreamSamplesResponse first;
  if (!stream->Read(&first) || !first.has_ack()) return FromGrpc(stream->Finish());
  const uint64_t resume_after = first.ack().highest_sequence();
  std::thread reader([&] {
    v1::StreamSamplesResponse resp;
    while (stream->Read(&resp)) {
      if (resp.has_estimate() && on_estimate) on_estimate(resp.estimate());
    }
  });
  absl::Status source_status;
  while (true) {
    absl::StatusOr<std::optional<v1::SampleBatch>> batch = next_batch();
    if (!batch.ok()) {
      source_status = batch.status();
      ctx.TryCancel();
      break;
    }
    if (!batch->has_value()) break;
    if ((*batch)->sequence() <= resume_after) continue;  // the server holds it already
    v1::StreamSamplesRequest req;
    *req.mutable_batch() = std::move(**batch);
    if (!stream->Write(req)) break;  // the server ended the stream: its status says why
  }
  stream->WritesDone();
  reader.join();
  const grpc::Status status = stream->Finish();
  if (!source_status.ok()) return source_status;
  return FromGrpc(status);
}

}  // namespace starref
