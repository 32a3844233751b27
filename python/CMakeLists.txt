# The Python module `tripose` (pybind11 over the C++ API, numpy in and out):
# calibrate, triangulate, the pose metrics, and load_lifter(...).lift(...)
# when the learning layer is built. Output: <build>/python/tripose*.so; use
# it with PYTHONPATH=<build>/python. Debian: pybind11-dev, python3-dev.
# Debian's interpreter (with python3-numpy), not another one first on PATH.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND OR NOT Python3_Development_FOUND)
  message(STATUS "pybind11 or the Python headers not found (pybind11-dev, python3-dev): no Python module")
  return()
endif()
pybind11_add_module(tripose_python NO_EXTRAS tripose_module.cc)
set_target_properties(tripose_python PROPERTIES OUTPUT_NAME tripose
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(tripose_python PRIVATE tripose::calib tripose::geometry tripose::core)
if(TRIPOSE_WITH_TORCH)
  target_link_libraries(tripose_python PRIVATE tripose::learn)
  target_compile_definitions(tripose_python PRIVATE TRIPOSE_HAVE_TORCH=1)
endif()
if(BUILD_TESTING)
  add_test(NAME python/calibrate_triangulate
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/python/test_tripose.py)
  set_tests_properties(python/calibrate_triangulate PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;TRIPOSE_BIN=$<TARGET_FILE:tripose>")
endif()
