# The Python package `starref` (client/python/starref) with the stubs generated from the proto,
# put together in ${PROJECT_BINARY_DIR}/python/starref, so that PYTHONPATH=build/python imports
# it after a build, and installed into the prefix's Python directory (Debian's layout:
# <prefix>/lib/python3/dist-packages, which Debian's /usr/bin/python3 reads for /usr and
# /usr/local). It runs on Debian's python3-grpcio, python3-protobuf and python3-numpy.
find_program(STARREF_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
set(STARREF_PYTHON_DIR ${PROJECT_BINARY_DIR}/python)
set(STARREF_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING "where cmake --install puts the Python package")
set(sources __init__.py client.py)
set(outputs ${STARREF_PYTHON_DIR}/starref/v1/__init__.py ${STARREF_PYTHON_DIR}/starref/v1/starref_pb2.py
            ${STARREF_PYTHON_DIR}/starref/v1/starref_pb2_grpc.py)
add_custom_command(
  OUTPUT ${outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${STARREF_PYTHON_DIR}/starref/v1
  COMMAND protobuf::protoc -I ${PROJECT_SOURCE_DIR}/proto --python_out ${STARREF_PYTHON_DIR}
          --grpc_python_out ${STARREF_PYTHON_DIR} --plugin=protoc-gen-grpc_python=${STARREF_GRPC_PYTHON_PLUGIN}
          ${PROJECT_SOURCE_DIR}/proto/starref/v1/starref.proto
  COMMAND ${CMAKE_COMMAND} -E touch ${STARREF_PYTHON_DIR}/starref/v1/__init__.py
  DEPENDS ${PROJECT_SOURCE_DIR}/proto/starref/v1/starref.proto
  COMMENT "Python stubs of starref.v1")
foreach(source ${sources})
  add_custom_command(
    OUTPUT ${STARREF_PYTHON_DIR}/starref/${source}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/starref/${source} ${STARREF_PYTHON_DIR}/starref/${source}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/starref/${source})
  list(APPEND outputs ${STARREF_PYTHON_DIR}/starref/${source})
endforeach()
add_custom_target(starref_python ALL DEPENDS ${outputs})
install(DIRECTORY ${STARREF_PYTHON_DIR}/starref DESTINATION ${STARREF_PYTHON_INSTALL_DIR}
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
