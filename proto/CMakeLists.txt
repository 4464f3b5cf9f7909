# starref_proto: the generated protobuf and gRPC code, built once and linked by server and client
# (never by the core).
add_library(starref_proto starref/v1/starref.proto starref/store/snapshot.proto grpc/health/v1/health.proto)
add_library(starref::proto ALIAS starref_proto)
set_target_properties(starref_proto PROPERTIES EXPORT_NAME proto)
target_include_directories(starref_proto PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(starref_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(starref_proto PRIVATE -w)  # generated code is not ours to warn about
protobuf_generate(TARGET starref_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET starref_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

# starref_translation: the one place that knows both the proto and the core types.
starref_library(starref_translation translation translation.cc)
target_link_libraries(starref_translation PUBLIC starref_proto starref_core absl::status absl::statusor
                      PRIVATE absl::str_format)
