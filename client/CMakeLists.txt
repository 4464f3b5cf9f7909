# starref_client_lib: file reading and the offline commands, shared by the CLI and the tests.
add_library(starref_client_lib
  batch_reader.cc
  cli_options.cc
  convert_command.cc
  csv_reader.cc
  estimate_command.cc
  file_util.cc
  remote_commands.cc
  sample_readers.cc
  simulate_command.cc
  starref_client.cc
  time_scale_header.cc
)
target_include_directories(starref_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(starref_client_lib
  PUBLIC starref_core starref_translation starref_proto gRPC::grpc++ absl::status absl::statusor absl::strings absl::time
  PRIVATE absl::str_format absl::flags)

add_executable(starref main.cc)
target_link_libraries(starref PRIVATE starref_client_lib absl::flags absl::flags_parse
                      absl::flags_usage absl::str_format)
