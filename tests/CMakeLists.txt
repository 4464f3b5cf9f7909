include(GoogleTest)

# The test data directory, read by tests through STARREF_TEST_DATA_DIR.
set(STARREF_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# Labels: `unit` (in-process, seconds, no root), `integration` (the real programs on loopback, a
# private PostgreSQL), `container` (images, needs root); the sanitizer build adds `sanitize` to
# all of them and `fuzz` to the fuzz targets. `ctest -L unit` is the quick loop.
if(STARREF_SANITIZE)
  set_property(DIRECTORY APPEND PROPERTY LABELS sanitize)
endif()

# starref_test(NAME [LABEL unit|integration] [PROPERTIES ...]): a GoogleTest executable.
function(starref_test name)
  cmake_parse_arguments(PARSE_ARGV 1 T "" "LABEL" "PROPERTIES")
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${name}.cc ${T_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE starref_warnings starref_core GTest::gmock_main absl::strings
                        absl::str_format PkgConfig::ERFA)
  target_compile_definitions(${name} PRIVATE
    STARREF_TEST_DATA_DIR="${STARREF_TEST_DATA_DIR}"
    STARREF_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${T_LABEL} ${T_PROPERTIES})
endfunction()

# starref_python_test(NAME SCRIPT SCRATCH TIMEOUT [LABEL L] [PROPERTIES ...]): a Python test of
# the real binaries and server, run with Debian's Python as SCRIPT BUILD_DIR SOURCE_DIR SCRATCH_DIR.
function(starref_python_test name script scratch timeout)
  cmake_parse_arguments(PARSE_ARGV 4 T "" "LABEL" "PROPERTIES")
  if(NOT T_LABEL)
    set(T_LABEL integration)
  endif()
  add_test(NAME ${name}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${script}
                   ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test-scratch/${scratch})
  set_tests_properties(${name} PROPERTIES TIMEOUT ${timeout} LABELS ${T_LABEL} ${T_PROPERTIES})
endfunction()

# A private PostgreSQL, started once for the tests that need one (tests/postgres_fixture).
set(STARREF_TEST_POSTGRES_DIR ${PROJECT_BINARY_DIR}/test-scratch/postgres)
add_test(NAME postgres_start COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/postgres_fixture start ${STARREF_TEST_POSTGRES_DIR})
add_test(NAME postgres_stop COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/postgres_fixture stop ${STARREF_TEST_POSTGRES_DIR})
set_tests_properties(postgres_start PROPERTIES FIXTURES_SETUP postgres LABELS integration)
set_tests_properties(postgres_stop PROPERTIES FIXTURES_CLEANUP postgres LABELS integration)

starref_test(rotation_test)
starref_test(samples_test)
starref_test(warnings_test)
starref_test(checks_test)
starref_test(clock_offset_search_test)
starref_test(verdict_unit_test)
starref_test(ins_error_model_test)
starref_test(diagnosis_test)
starref_test(time_test)
starref_test(eop_test)
starref_test(frames_test)
starref_test(aberration_test)
starref_test(estimation_test)
starref_test(observability_advice_test)
starref_test(align_test)
starref_test(assessment_test)
starref_test(commit_queue_test)
target_link_libraries(commit_queue_test PRIVATE starref_server_lib)
starref_test(store_health_test)
target_link_libraries(store_health_test PRIVATE starref_server_lib)
starref_test(service_inprocess_test)
target_link_libraries(service_inprocess_test PRIVATE starref_server_lib)
starref_test(session_store_test LABEL integration PROPERTIES FIXTURES_REQUIRED postgres
             ENVIRONMENT STARREF_TEST_POSTGRES=${STARREF_TEST_POSTGRES_DIR}/uri)
target_link_libraries(session_store_test PRIVATE starref_server_lib SQLite::SQLite3 PostgreSQL::PostgreSQL)
target_link_libraries(frames_test PRIVATE starref_formats)
target_link_libraries(eop_test PRIVATE starref_formats)
starref_test(csv_reader_test)
target_link_libraries(csv_reader_test PRIVATE starref_formats)
starref_test(aem_test)
target_link_libraries(aem_test PRIVATE starref_formats)
starref_test(convert_cli_test LABEL integration)
target_link_libraries(convert_cli_test PRIVATE starref_formats)
add_dependencies(convert_cli_test starref)
target_compile_definitions(convert_cli_test PRIVATE STARREF_PROGRAM="$<TARGET_FILE:starref>")

# End-to-end tests of estimate/simulate through the real binary, with Debian's Python.
add_test(NAME estimate_cli
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/estimate_cli_test.py
                 $<TARGET_FILE:starref> ${STARREF_TEST_DATA_DIR} ${PROJECT_BINARY_DIR}/test-scratch/estimate_cli)
set_tests_properties(estimate_cli PROPERTIES TIMEOUT 600 LABELS integration)

# The real server on loopback, driven by the real client and by Python stubs from the proto.
starref_python_test(service_integration service_test.py service 600)

# The command line with live sessions: text, watch, interrupted streams taken up, cleanup.
starref_python_test(cli_sessions cli_sessions_test.py cli_sessions 600)

# The HTTP/JSON face: a flight over HTTP only, server-sent events, bad requests, metrics.
starref_python_test(http http_test.py http 600)
# The Python package (client/python) as a notebook uses it, against the real server.
starref_python_test(python_client python_client_test.py python_client 600)
# CCSDS AEM in (estimate, submit, stream, convert) and out (--reference-out), and JSON exports.
starref_python_test(aem_cli aem_cli_test.py aem_cli 600)
# The pages in headless Chromium (Selenium); screenshots and the printed report in
# test-artifacts/web.
starref_python_test(web web_test.py web 600)

# The verdict: the common mistakes through the real binary and server are not OK and name their
# cause; clean flights are OK.
starref_python_test(verdict verdict_test.py verdict 600)
starref_python_test(diagnosis_cli diagnosis_cli_test.py diagnosis_cli 600)

# Durability: kill -9 during a live stream, restarts, a full disk, refused data directories.
starref_python_test(durability durability_test.py durability 900)

# Security: TLS, mTLS, bearer tokens, per-session authorisation, listen-address rules.
starref_python_test(security security_test.py security 600)

# Scale-out: two replicas on a private PostgreSQL behind nginx; kill -9 and SIGSTOP of the writer.
starref_python_test(scaleout scaleout_test.py scaleout 600)

# Containers: `make container`, the image run with podman, and the compose deployment. Once, in
# the main build (the image builds its own binaries; a sanitizer pass adds nothing); started
# first, since building the image takes longest.
if(NOT STARREF_SANITIZE)
  starref_python_test(container container_test.py container 1800 LABEL container PROPERTIES COST 100000)
endif()

# The API's promises to third-party clients: acks and sequence gaps on every store engine, 4 MiB
# responses, request bounds, health by name, idempotent creates, watches that end.
starref_python_test(api_contract api_contract_test.py api_contract 900)

# The installed package: `cmake --install` into a temporary prefix, and an outside CMake project
# built on it. Not under the sanitizers (the outside project is an ordinary build).
if(NOT STARREF_SANITIZE)
  starref_python_test(package package_test.py package 600)
endif()

# The server's, the client's, the translation's and the flight assessment's parts on their own;
# the client against a server of this process on loopback (integration).
starref_test(rate_limiter_test)
starref_test(access_test)
target_link_libraries(access_test PRIVATE starref_server_lib)
starref_test(batch_reader_test)
target_link_libraries(batch_reader_test PRIVATE starref_client)
starref_test(flight_assessment_test)
starref_test(translation_test)
target_link_libraries(translation_test PRIVATE starref_translation)
starref_test(starref_client_test LABEL integration)
target_link_libraries(starref_client_test PRIVATE starref_client starref_server_lib)
starref_test(session_state_test)

# Hostile input to the HTTP face: bounds before authentication, cross-site requests, framing.
starref_python_test(hostile hostile_test.py hostile 600)
