# starref_core: rotations, time, Earth orientation, frames and the estimation. No gRPC, no
# storage, no file I/O.
configure_file(version.h.in ${PROJECT_BINARY_DIR}/include/core/version.h @ONLY)

starref_library(starref_core core
  aberration.cc
  align.cc
  assessment.cc
  clock_offset_search.cc
  clock_drift.cc
  correlated_estimation.cc
  diagnosis.cc
  estimation.cc
  flight_assessment.cc
  input_conventions.cc
  ins_characterization.cc
  ins_error_fit.cc
  ins_error_model.cc
  noise_model.cc
  observability_advice.cc
  retry_hint.cc
  checks.cc
  eop.cc
  frames.cc
  rotation.cc
  samples.cc
  sim.cc
  time.cc
  verdict.cc
  warnings.cc
)
target_link_libraries(starref_core
  PUBLIC
    Eigen3::Eigen
    absl::status
    absl::statusor
    absl::flat_hash_set
  PRIVATE
    absl::strings
    absl::str_format
    Boost::headers
    PkgConfig::ERFA
    starref::geographiclib
)
