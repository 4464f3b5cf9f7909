# starref_web: the pages the HTTP listener serves (index.html, session.html and their scripts and
# styles, in this folder) and the self-contained report built from them. Programs run from the
# build tree read this folder; installed ones read <prefix>/share/starref/web. The chart library
# is Debian's libjs-dygraphs, read where the package puts it. The IERS table the programs ship
# (an EOP 14 C04 extract, 2015-2022) is found the same way.
starref_library(starref_web web
  web_assets.cc
  report_page.cc
)
target_compile_definitions(starref_web PRIVATE
  STARREF_SOURCE_WEB_DIR="${PROJECT_SOURCE_DIR}/web"
  STARREF_BUILD_PROGRAM_DIR="${STARREF_PROGRAM_DIR}"
  STARREF_INSTALLED_WEB_SUBDIR="${CMAKE_INSTALL_DATADIR}/starref/web"
  STARREF_SOURCE_EOP_TABLE="${PROJECT_SOURCE_DIR}/tests/data/eop/eopc04_IAU2000.2015-2022"
  STARREF_INSTALLED_EOP_TABLE="${CMAKE_INSTALL_DATADIR}/starref/eop/eopc04_IAU2000.2015-2022"
  STARREF_CHART_LIBRARY_DIR="/usr/share/javascript/dygraphs")
target_link_libraries(starref_web PUBLIC absl::status absl::statusor absl::strings)
