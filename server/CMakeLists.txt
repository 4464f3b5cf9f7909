# starref_server_lib: sessions, the gRPC service, its HTTP/JSON face and metrics; starref-server:
# the executable.
starref_library(starref_server_lib server
  access.cc
  auth_throttle.cc
  attitude_errors_reactor.cc
  commit_queue.cc
  flight_session.cc
  http_gateway.cc
  http_server.cc
  memory_store.cc
  metrics.cc
  postgres_store.cc
  request_bounds.cc
  service.cc
  stream_samples_reactor.cc
  session_registry.cc
  sqlite_store.cc
  store_health.cc
  watch_reactor.cc
)
target_link_libraries(starref_server_lib PUBLIC starref_translation starref_core starref_proto gRPC::grpc++ starref_web
                      PRIVATE starref_formats absl::str_format SQLite::SQLite3 OpenSSL::Crypto PostgreSQL::PostgreSQL
                              OpenSSL::SSL Boost::headers prometheus-cpp::core)

starref_program(starref-server main.cc)
target_link_libraries(starref-server PRIVATE starref_server_lib starref_formats gRPC::grpc++_reflection
                      absl::flags absl::flags_config absl::flags_parse absl::flags_usage absl::str_format)
