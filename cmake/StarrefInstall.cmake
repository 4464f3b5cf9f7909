# `cmake --install`: the two programs, the libraries with their headers under
# <prefix>/include/starref/<folder>/, and a CMake package so that an outside project does
#   find_package(starref CONFIG REQUIRED)
#   target_link_libraries(app PRIVATE starref::core)   # or starref::formats, starref::client
# and includes <starref/core/rotation.h>.

install(TARGETS starref starref-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The pages the server's HTTP listener serves and `starref report` builds on (web/web_assets.h).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/starref/web
        FILES_MATCHING PATTERN "*.html" PATTERN "*.js" PATTERN "*.css")

# The IERS table `simulate` uses when no Earth orientation is given (web/web_assets.h). OPTIONAL:
# the server image's build context leaves tests/ out, and its programs are given --eop.
install(FILES ${PROJECT_SOURCE_DIR}/tests/data/eop/eopc04_IAU2000.2015-2022 DESTINATION ${CMAKE_INSTALL_DATADIR}/starref/eop
        OPTIONAL)

set(STARREF_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/starref)
install(TARGETS starref_core starref_formats starref_proto starref_translation starref_client
        EXPORT starrefTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT starrefTargets NAMESPACE starref:: DESTINATION ${STARREF_PACKAGE_DIR})

foreach(folder core formats client proto)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/starref/${folder}
          FILES_MATCHING PATTERN "*.h" PATTERN "cli" EXCLUDE)
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/include/core/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/starref/core)
# The generated API headers, found as <starref/v1/starref.pb.h> like in the build tree.
install(DIRECTORY ${PROJECT_BINARY_DIR}/proto/starref/v1/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/starref/v1
        FILES_MATCHING PATTERN "*.pb.h")
install(FILES ${PROJECT_SOURCE_DIR}/proto/starref/v1/starref.proto DESTINATION ${CMAKE_INSTALL_DATADIR}/starref/proto/starref/v1)

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/starrefConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/starrefConfig.cmake
                              INSTALL_DESTINATION ${STARREF_PACKAGE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/starrefConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/starrefConfig.cmake ${PROJECT_BINARY_DIR}/starrefConfigVersion.cmake
        DESTINATION ${STARREF_PACKAGE_DIR})
