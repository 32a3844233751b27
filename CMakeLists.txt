cmake_minimum_required(VERSION 3.18)
project(tripose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TRIPOSE_WITH_TORCH "Build the learning layer (LibTorch)" ON)
option(TRIPOSE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(TRIPOSE_BUILD_BENCHMARKS "Build Google Benchmark programs (the bench scripts turn it on)" OFF)
option(TRIPOSE_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(BUILD_TESTING "Build the tests (GoogleTest) and register them with ctest" ON)
option(TRIPOSE_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(TRIPOSE_PYTHON "Build the Python module (pybind11)" ON)

# The static libraries also go into the Python module (a shared object).
if(TRIPOSE_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

# Warnings on for the project's own code.
add_compile_options(-Wall -Wextra)
if(TRIPOSE_WERROR)
  add_compile_options(-Werror)
endif()

if(TRIPOSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer build (scripts/fuzz.sh): every library is compiled with coverage
# instrumentation plus ASan and UBSan; each *_fuzz.cc becomes a program
# fuzz_<layer>_<name> linked with the libFuzzer driver.
if(TRIPOSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TRIPOSE_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core calib3d imgproc imgcodecs videoio)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
endif()
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(toml11 REQUIRED)
if(TRIPOSE_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
endif()
if(TRIPOSE_WITH_TORCH)
  find_package(Torch REQUIRED)
  # The learning layer's own at::parallel_for calls (learn/models.cc) are
  # inline templates: compiled without OpenMP they run serially, whatever
  # at::set_num_threads says. LibTorch itself uses GCC's libgomp.
  find_package(OpenMP REQUIRED COMPONENTS CXX)
endif()

if(BUILD_TESTING)
  enable_testing()
endif()

# Where the read-only shared data lives; tests skip when it is absent.
set(TRIPOSE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "shared data directory")

# tripose_add_test(<folder> <name> SOURCES ... LIBS ...): one gtest binary,
# registered with ctest as "<folder>/<name>".
function(tripose_add_test folder name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  set(target test_${folder}_${name})
  add_executable(${target} ${T_SOURCES})
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(${target} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    TRIPOSE_SHARED_DIR="${TRIPOSE_SHARED_DIR}"
    TRIPOSE_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    TRIPOSE_BINARY_DIR="${CMAKE_BINARY_DIR}")
  add_test(NAME ${folder}/${name} COMMAND ${target})
  set_tests_properties(${folder}/${name} PROPERTIES TIMEOUT 600)
endfunction()

# Public headers live in include/tripose/<layer>/ and are installed;
# src/tripose/<layer>/ holds the sources and the internal headers.
set(TRIPOSE_INCLUDE_DIR ${CMAKE_SOURCE_DIR}/include)

# tripose_layer(<layer> DEPS ... [TEST_LIBS ...]): one library per folder from
# its *.cc files (tests, benchmarks and fuzzers excluded); every *_test.cc is a
# ctest "<layer>/<name>", every *_benchmark.cc a program bench_<layer>_<name>.
function(tripose_layer layer)
  cmake_parse_arguments(L "" "" "DEPS;TEST_LIBS;EXCLUDE" ${ARGN})
  set(dir ${CMAKE_SOURCE_DIR}/src/tripose/${layer})
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*.cc)
  list(FILTER srcs EXCLUDE REGEX "_test\\.cc$|_benchmark\\.cc$|_fuzz\\.cc$|/main\\.cc$")
  foreach(x ${L_EXCLUDE})
    list(REMOVE_ITEM srcs ${dir}/${x})
  endforeach()
  if(TRIPOSE_FUZZ AND layer STREQUAL "geometry")
    # The fuzz build only builds the readers (core, io, and learn's checkpoint
    # reader with LibTorch): of geometry they use the camera model and the
    # pose metrics, so the rest is not compiled there.
    list(FILTER srcs INCLUDE REGEX "/(camera|rotation|metrics)\\.cc$")
  endif()
  if(srcs)
    add_library(tripose_${layer} ${srcs})
    target_link_libraries(tripose_${layer} PUBLIC ${L_DEPS})
    target_include_directories(tripose_${layer}
      PUBLIC $<BUILD_INTERFACE:${TRIPOSE_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>
      PRIVATE ${CMAKE_SOURCE_DIR}/src)
  else()
    add_library(tripose_${layer} INTERFACE)
    target_link_libraries(tripose_${layer} INTERFACE ${L_DEPS})
    target_include_directories(tripose_${layer}
      INTERFACE $<BUILD_INTERFACE:${TRIPOSE_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
  endif()
  # tripose::<layer> for users of the installed package and of the tree.
  set_target_properties(tripose_${layer} PROPERTIES EXPORT_NAME ${layer})
  add_library(tripose::${layer} ALIAS tripose_${layer})
  set_property(GLOBAL APPEND PROPERTY TRIPOSE_LAYERS tripose_${layer})
  if(BUILD_TESTING)
    file(GLOB tests CONFIGURE_DEPENDS ${dir}/*_test.cc)
    foreach(t ${tests})
      get_filename_component(n ${t} NAME_WE)
      string(REGEX REPLACE "_test$" "" n ${n})
      tripose_add_test(${layer} ${n} SOURCES ${t} LIBS tripose_${layer} ${L_TEST_LIBS})
    endforeach()
  endif()
  if(TRIPOSE_FUZZ)
    file(GLOB fuzzers CONFIGURE_DEPENDS ${dir}/*_fuzz.cc)
    foreach(f ${fuzzers})
      get_filename_component(n ${f} NAME_WE)
      string(REGEX REPLACE "_fuzz$" "" n ${n})
      add_executable(fuzz_${layer}_${n} ${f})
      target_include_directories(fuzz_${layer}_${n} PRIVATE ${CMAKE_SOURCE_DIR}/src)
      target_link_libraries(fuzz_${layer}_${n} PRIVATE tripose_${layer})
      target_link_options(fuzz_${layer}_${n} PRIVATE -fsanitize=fuzzer)
      set_target_properties(fuzz_${layer}_${n} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
    endforeach()
  endif()
  if(TRIPOSE_BUILD_BENCHMARKS AND TARGET benchmark::benchmark)
    file(GLOB benches CONFIGURE_DEPENDS ${dir}/*_benchmark.cc)
    foreach(b ${benches})
      get_filename_component(n ${b} NAME_WE)
      string(REGEX REPLACE "_benchmark$" "" n ${n})
      add_executable(bench_${layer}_${n} ${b})
      target_include_directories(bench_${layer}_${n} PRIVATE ${CMAKE_SOURCE_DIR}/src)
      target_link_libraries(bench_${layer}_${n} PRIVATE tripose_${layer} ${L_TEST_LIBS} benchmark::benchmark)
    endforeach()
  endif()
endfunction()

# cli is not a library layer: it builds the programs (its own CMakeLists.txt).
foreach(layer core geometry calib io synth learn detect pipeline cli)
  if(EXISTS ${CMAKE_SOURCE_DIR}/src/tripose/${layer}/CMakeLists.txt)
    if((layer STREQUAL "learn" OR layer STREQUAL "detect") AND NOT TRIPOSE_WITH_TORCH)
      continue()
    endif()
    add_subdirectory(src/tripose/${layer})
  endif()
endforeach()

# ---- install: the libraries, the public headers and a CMake package
# (find_package(tripose) gives tripose::core, tripose::geometry, ...,
# tripose::pipeline; see examples/).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
get_property(tripose_layers GLOBAL PROPERTY TRIPOSE_LAYERS)
install(TARGETS ${tripose_layers} EXPORT tripose-targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${TRIPOSE_INCLUDE_DIR}/tripose DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT tripose-targets NAMESPACE tripose:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tripose)
set(TRIPOSE_PACKAGE_WITH_TORCH ${TRIPOSE_WITH_TORCH})
configure_package_config_file(cmake/tripose-config.cmake.in ${CMAKE_BINARY_DIR}/tripose-config.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tripose)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/tripose-config-version.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/tripose-config.cmake ${CMAKE_BINARY_DIR}/tripose-config-version.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tripose)
install(TARGETS tripose RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The vendored MoveNet models (scripts/vendor_models.sh) for `tripose detect`
# of an installed tripose: <prefix>/share/tripose/models/movenet/<model>/.
if(TRIPOSE_WITH_TORCH AND EXISTS ${CMAKE_SOURCE_DIR}/third_party/models/movenet)
  install(DIRECTORY ${CMAKE_SOURCE_DIR}/third_party/models/movenet DESTINATION ${CMAKE_INSTALL_DATADIR}/tripose/models)
endif()
# The shipped default lifter (models/lifter/default.pt) for `tripose infer`.
if(TRIPOSE_WITH_TORCH AND EXISTS ${CMAKE_SOURCE_DIR}/models/lifter)
  install(DIRECTORY ${CMAKE_SOURCE_DIR}/models/lifter DESTINATION ${CMAKE_INSTALL_DATADIR}/tripose/models)
endif()
if(TARGET tripose-learn)
  install(TARGETS tripose-learn RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

if(BUILD_TESTING AND NOT TRIPOSE_FUZZ AND NOT TRIPOSE_SANITIZE)
  # The installed package as a user sees it: install into a temporary
  # prefix, build examples/calibrate_triangulate against it, run it.
  add_test(NAME examples/installed_package
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/examples/installed_package.sh ${CMAKE_BINARY_DIR}
                   ${CMAKE_SOURCE_DIR}/examples/calibrate_triangulate)
  set_tests_properties(examples/installed_package PROPERTIES TIMEOUT 900)
endif()

if(TRIPOSE_PYTHON AND NOT TRIPOSE_FUZZ)
  add_subdirectory(python)
endif()
