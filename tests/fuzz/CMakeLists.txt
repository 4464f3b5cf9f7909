# libFuzzer targets (clang, -DSTARREF_FUZZ=ON; built by `make test`'s sanitizer pass). Each runs
# as a ctest for STARREF_FUZZ_SECONDS from its seed corpus in tests/fuzz/corpus/NAME; inputs it
# finds go to the build tree, and a crash found while writing a target stays in the corpus.
set(STARREF_FUZZ_SECONDS 15 CACHE STRING "seconds each fuzz target runs under ctest")
function(starref_fuzzer name)
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  target_link_libraries(${name}_fuzz PRIVATE starref_warnings ${ARGN})
  target_compile_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  set(found ${PROJECT_BINARY_DIR}/fuzz-found/${name})
  file(MAKE_DIRECTORY ${found})
  add_test(NAME fuzz_${name}
           COMMAND ${name}_fuzz -max_total_time=${STARREF_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048
                   -print_final_stats=1 ${found} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_${name} PROPERTIES TIMEOUT 300 LABELS "fuzz;sanitize")
endfunction()

starref_fuzzer(samples_csv starref_formats)
starref_fuzzer(time_text starref_core)
starref_fuzzer(eop_table starref_core)
starref_fuzzer(sample_batch starref_server_lib)
