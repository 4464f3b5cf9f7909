# How starref's own targets are declared: warnings as an INTERFACE target linked privately by
# everything we compile (never by generated code), and libraries whose include directories are
# the source tree while building and <prefix>/include/starref once installed.

add_library(starref_warnings INTERFACE)
# Designated initializers leave members to their defaults on purpose.
target_compile_options(starref_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-missing-field-initializers
  $<$<BOOL:${STARREF_WERROR}>:-Werror>)

# starref_library(NAME EXPORT_NAME SOURCES...): a static library of the source tree, exported as
# starref::EXPORT_NAME. Installed headers keep their folders (<starref/core/rotation.h>), and
# <prefix>/include/starref is on the include path too, so the headers' own "core/…" includes
# resolve.
function(starref_library name export_name)
  add_library(${name} ${ARGN})
  add_library(starref::${export_name} ALIAS ${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${export_name})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/starref>)
  target_link_libraries(${name} PRIVATE $<BUILD_INTERFACE:starref_warnings>)
endfunction()

# starref_program(NAME SOURCES...): an executable of ours, built into bin/ of the build tree.
function(starref_program name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE starref_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${STARREF_PROGRAM_DIR})
endfunction()
