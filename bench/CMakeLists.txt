# Benchmarks: run by `make bench` (scripts/bench), never by `make test`.
add_executable(conversion_bench conversion_bench.cc)
target_include_directories(conversion_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(conversion_bench PRIVATE starref_core benchmark::benchmark PkgConfig::ERFA
                      absl::str_format)

add_executable(interpolation_error interpolation_error.cc)
target_link_libraries(interpolation_error PRIVATE starref_core PkgConfig::ERFA absl::str_format)

add_executable(estimator_bench estimator_bench.cc)
target_include_directories(estimator_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(estimator_bench PRIVATE starref_core benchmark::benchmark)

add_executable(accuracy_table accuracy_table.cc)
target_link_libraries(accuracy_table PRIVATE starref_core)

add_executable(ingest_load ingest_load.cc)
target_link_libraries(ingest_load PRIVATE starref_server_lib starref_core)

add_executable(session_soak session_soak.cc)
target_link_libraries(session_soak PRIVATE starref_server_lib starref_core)
