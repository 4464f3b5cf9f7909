# starref_formats: the files of the field, read and written — CSV samples, the time-scale line,
# IERS Earth orientation tables, the per-epoch attitude-error CSV. Depends on the core only (no gRPC, no proto).
starref_library(starref_formats formats
  attitude_error_csv.cc
  csv_reader.cc
  file_util.cc
  sample_readers.cc
  time_scale_header.cc
)
target_link_libraries(starref_formats
  PUBLIC starref_core absl::status absl::statusor absl::strings
  PRIVATE absl::str_format)
