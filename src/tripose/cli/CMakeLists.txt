add_executable(tripose main.cc)
# Commands register themselves from static initialisers in the pipeline
# library, so the whole archive is linked in.
target_link_libraries(tripose PRIVATE -Wl,--whole-archive tripose_pipeline -Wl,--no-whole-archive tripose_pipeline)
set_target_properties(tripose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
