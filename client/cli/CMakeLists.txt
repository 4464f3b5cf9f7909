# starref: the command line. Its flags live here, in the program; the libraries it stands on take
# option structs.
starref_program(starref
  main.cc
  cli_options.cc
  commands.cc
  convert_command.cc
  estimate_command.cc
  assessment_text.cc
  remote_commands.cc
  reference_export.cc
  report_command.cc
  simulate_command.cc
)
target_link_libraries(starref PRIVATE starref_web starref_client starref_formats starref_translation starref_core
                      absl::flags absl::flags_reflection absl::flags_config absl::flags_parse absl::flags_usage absl::str_format)
