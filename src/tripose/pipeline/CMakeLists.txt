# The jobs a user runs (RunXImpl(options)). The ones that need LibTorch
# (train, infer, bench, detect and the demo, which trains) or OpenCV's video
# and image I/O (render, detect) form a second library,
# tripose_pipeline_learn, so that the `tripose` program leaves LibTorch and
# OpenCV out (cli/main.cc; without them it loads 40 shared libraries instead
# of 257 and starts in a fraction of the time); without LibTorch they are
# all built into tripose_pipeline.
set(TRIPOSE_PIPELINE_LEARN_SOURCES train.cc infer.cc bench.cc demo.cc detect.cc render.cc viewer.cc)
if(TRIPOSE_WITH_TORCH)
  tripose_layer(pipeline DEPS tripose_calib tripose_io tripose_synth tripose_geometry
                EXCLUDE ${TRIPOSE_PIPELINE_LEARN_SOURCES}
                TEST_LIBS tripose_pipeline_learn tripose_cli_learn)
  list(TRANSFORM TRIPOSE_PIPELINE_LEARN_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  add_library(tripose_pipeline_learn ${TRIPOSE_PIPELINE_LEARN_SOURCES})
  target_link_libraries(tripose_pipeline_learn PUBLIC tripose_pipeline tripose_learn tripose_detect ${OpenCV_LIBS})
  target_include_directories(tripose_pipeline_learn
    PUBLIC $<BUILD_INTERFACE:${TRIPOSE_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>
    PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_compile_definitions(tripose_pipeline_learn PUBLIC TRIPOSE_HAVE_TORCH=1)
  set_target_properties(tripose_pipeline_learn PROPERTIES EXPORT_NAME pipeline_learn)
  add_library(tripose::pipeline_learn ALIAS tripose_pipeline_learn)
  set_property(GLOBAL APPEND PROPERTY TRIPOSE_LAYERS tripose_pipeline_learn)
  set(TRIPOSE_THREE_TARGET tripose_pipeline_learn)
else()
  # detect.cc runs MoveNet on LibTorch: not built without it.
  tripose_layer(pipeline DEPS tripose_calib tripose_io tripose_synth tripose_geometry ${OpenCV_LIBS}
                EXCLUDE detect.cc TEST_LIBS tripose_cli)
  set(TRIPOSE_THREE_TARGET tripose_pipeline)
endif()
# three.js for the HTML viewer of `tripose render --html`, embedded at build time.
include(${CMAKE_SOURCE_DIR}/cmake/vendor_three.cmake)
