# Every dependency is a Debian package installed by scripts/install-deps; nothing is fetched.
find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(absl REQUIRED CONFIG)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)

# Debian ships only a find module for GeographicLib (variables, no target).
list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)
find_package(GeographicLib REQUIRED)
if(NOT TARGET starref::geographiclib)
  add_library(starref::geographiclib INTERFACE IMPORTED)
  set_target_properties(starref::geographiclib PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${GeographicLib_INCLUDE_DIRS}"
    INTERFACE_LINK_LIBRARIES "${GeographicLib_LIBRARIES}")
endif()

# Protobuf 3.21 on Debian: module mode only (its CONFIG package is incomplete).
find_package(Protobuf REQUIRED)
find_package(gRPC REQUIRED CONFIG)

if(STARREF_BUILD_TESTS)
  find_package(GTest REQUIRED CONFIG)
endif()
if(STARREF_BUILD_BENCH)
  find_package(benchmark REQUIRED CONFIG)
endif()
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)  # libcrypto: SHA-256 of bearer tokens
find_package(PostgreSQL REQUIRED)  # libpq: the shared store of replicas (--store postgres://…)
find_package(Boost 1.74 REQUIRED)  # Beast and Asio: the HTTP/JSON face (--http-listen)
if(STARREF_BUILD_BENCH)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # the HTTP benchmark's client
endif()
find_package(prometheus-cpp REQUIRED CONFIG)  # /metrics: the registry and its text format
