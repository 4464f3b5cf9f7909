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

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(StarrefDependencies)

# Designated initializers leave members to their defaults on purpose.
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-missing-field-initializers)
if(STARREF_WERROR)
  add_compile_options(-Werror)
endif()

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(client)
if(STARREF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(STARREF_BUILD_BENCH)
  add_subdirectory(bench)
endif()
