cmake_minimum_required(VERSION 3.25)
project(starref VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(STARREF_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
option(STARREF_BUILD_TESTS "Build the tests" ON)
option(STARREF_BUILD_BENCH "Build the benchmarks" ON)
option(STARREF_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(STARREF_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(StarrefDependencies)
include(StarrefTargets)

# The two programs sit side by side in the build tree, as they do once installed.
set(STARREF_PROGRAM_DIR "${PROJECT_BINARY_DIR}/bin")

if(STARREF_SANITIZE)
  # Any undefined behaviour stops the program, so a test that meets it fails.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Layers, each depending only on those before it: core → formats → proto (API + translation) →
# client (the gRPC client) and server, side by side; the command line on formats and client.
add_subdirectory(core)
add_subdirectory(formats)
add_subdirectory(proto)
add_subdirectory(client)
add_subdirectory(client/python)
add_subdirectory(web)
add_subdirectory(client/cli)
add_subdirectory(server)
if(STARREF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(STARREF_FUZZ)
    add_subdirectory(tests/fuzz)
  endif()
endif()
if(STARREF_BUILD_BENCH)
  add_subdirectory(bench)
endif()

include(StarrefInstall)
