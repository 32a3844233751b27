# Vendors three.js into the program that renders at build time, for the HTML
# viewer of `tripose render --html`. Included from
# src/tripose/pipeline/CMakeLists.txt after the pipeline libraries, with
# TRIPOSE_THREE_TARGET the one that holds render.cc.
#
# scripts/vendor_web.sh installs the pinned npm package (third_party/web,
# `npm ci`); at every build the custom target below turns
# node_modules/three/build/three.min.js into a C++ source (rewritten only
# when it changed), compiled into TRIPOSE_THREE_TARGET. Without the file the
# source holds an empty string and `tripose render --html` fails with a
# message saying how to vendor it. Nothing is fetched at run time.
set(TRIPOSE_THREE_JS "${CMAKE_SOURCE_DIR}/third_party/web/node_modules/three/build/three.min.js"
    CACHE FILEPATH "three.js (non-module build) inlined into the HTML viewer")
set(_tripose_three_cc "${CMAKE_BINARY_DIR}/generated/tripose/three_js.cc")
add_custom_target(tripose_vendor_three ALL
  COMMAND ${CMAKE_COMMAND} -DTHREE_JS=${TRIPOSE_THREE_JS} -DOUT=${_tripose_three_cc}
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_three.cmake
  BYPRODUCTS ${_tripose_three_cc}
  COMMENT "Embedding vendored three.js (${TRIPOSE_THREE_JS})"
  VERBATIM)
# The first configure needs the file to exist for the library's source list.
if(NOT EXISTS ${_tripose_three_cc})
  execute_process(COMMAND ${CMAKE_COMMAND} -DTHREE_JS=${TRIPOSE_THREE_JS} -DOUT=${_tripose_three_cc}
                  -P ${CMAKE_SOURCE_DIR}/cmake/embed_three.cmake)
endif()
target_sources(${TRIPOSE_THREE_TARGET} PRIVATE ${_tripose_three_cc})
add_dependencies(${TRIPOSE_THREE_TARGET} tripose_vendor_three)
