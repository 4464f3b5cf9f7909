# starref_core: rotations, time, Earth orientation and frames. No gRPC, no storage, no file I/O.
add_library(starref_core
  aberration.cc
  align.cc
  estimation.cc
  noise_model.cc
  checks.cc
  eop.cc
  frames.cc
  rotation.cc
  sim.cc
  time.cc
  warnings.cc
)
target_include_directories(starref_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(starref_core
  PUBLIC
    Eigen3::Eigen
    absl::status
    absl::statusor
    absl::flat_hash_set
  PRIVATE
    absl::strings
    absl::str_format
    PkgConfig::ERFA
    starref::geographiclib
)
