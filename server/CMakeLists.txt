# starref_server_lib: sessions and the gRPC service; starref-server: the executable.
add_library(starref_server_lib access.cc flight_session.cc session_registry.cc service.cc commit_queue.cc memory_store.cc
            request_bounds.cc
            sqlite_store.cc postgres_store.cc)
target_include_directories(starref_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(starref_server_lib PUBLIC starref_translation starref_core starref_proto gRPC::grpc++
                      PRIVATE absl::str_format SQLite::SQLite3 OpenSSL::Crypto PostgreSQL::PostgreSQL)

add_executable(starref-server main.cc)
target_link_libraries(starref-server PRIVATE starref_server_lib starref_client_lib gRPC::grpc++_reflection
                      absl::flags absl::flags_parse absl::flags_usage absl::str_format)
