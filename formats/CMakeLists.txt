# starref_formats: the files of the field, read and written — CSV samples, the time-scale line,
# IERS Earth orientation tables, the per-epoch attitude-error CSV, CCSDS attitude ephemeris messages. Depends on the core only (no gRPC, no proto).
starref_library(starref_formats formats
  aem_reader.cc
  aem_writer.cc
  attitude_error_csv.cc
  csv_reader.cc
  file_util.cc
  json_columns.cc
  sample_readers.cc
  time_scale_header.cc
)
target_link_libraries(starref_formats
  PUBLIC starref_core absl::status absl::statusor absl::strings
  PRIVATE absl::str_format absl::flat_hash_map)
