# Benchmarks: run by `make bench` (scripts/bench), never by `make test`.
add_executable(conversion_bench conversion_bench.cc)
target_include_directories(conversion_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(conversion_bench PRIVATE starref_core benchmark::benchmark PkgConfig::ERFA
                      absl::str_format)

add_executable(interpolation_error interpolation_error.cc)
target_link_libraries(interpolation_error PRIVATE starref_core PkgConfig::ERFA absl::str_format)

# The load benchmarks' flight and its batches, core types only.
add_library(starref_load_flight STATIC load_flight.cc)
target_include_directories(starref_load_flight PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(starref_load_flight PUBLIC starref_core)

add_executable(estimator_bench estimator_bench.cc)
target_include_directories(estimator_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(estimator_bench PRIVATE starref_core starref_load_flight benchmark::benchmark)

add_executable(clock_search_bench clock_search_bench.cc)
target_include_directories(clock_search_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(clock_search_bench PRIVATE starref_core benchmark::benchmark)

add_executable(accuracy_table accuracy_table.cc)
target_link_libraries(accuracy_table PRIVATE starref_core)
add_executable(ins_error_table ins_error_table.cc)
target_link_libraries(ins_error_table PRIVATE starref_core)

# The end-to-end load drivers share their flight, stream and statistics helpers.
add_library(starref_load_common STATIC load_common.cc)
target_include_directories(starref_load_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(starref_load_common PUBLIC starref_core starref_load_flight starref_translation starref_proto gRPC::grpc++)

foreach(driver ingest_load session_soak durable_ingest recovery_time secure_ingest replica_ingest http_ingest)
  add_executable(${driver} ${driver}.cc)
  target_link_libraries(${driver} PRIVATE starref_load_common starref_server_lib starref_core)
endforeach()
target_link_libraries(secure_ingest PRIVATE starref_formats)
target_link_libraries(http_ingest PRIVATE PkgConfig::HTTPLIB)

# Ours: the project's warnings, and the source tree on the include path.
foreach(target conversion_bench interpolation_error starref_load_flight estimator_bench clock_search_bench
               accuracy_table ins_error_table starref_load_common ingest_load session_soak durable_ingest recovery_time
               secure_ingest replica_ingest http_ingest)
  target_link_libraries(${target} PRIVATE starref_warnings)
endforeach()
