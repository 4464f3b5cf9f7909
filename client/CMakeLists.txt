# starref_client: the gRPC client library — sessions, resumable streams, and the sample batches
# it builds from files.
starref_library(starref_client client
  batch_reader.cc
  starref_client.cc
)
target_link_libraries(starref_client
  PUBLIC starref_formats starref_translation starref_proto gRPC::grpc++ absl::status absl::statusor
         absl::strings absl::time
  PRIVATE absl::str_format)
