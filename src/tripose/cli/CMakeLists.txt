# The command table is cli/main.cc; each command is cli/<name>_command.cc.
# `tripose` leaves LibTorch out: it runs `tripose-learn` (same folder) for
# train, infer, bench and demo, so that the other commands start at once.
set(cli_base command.cc calibrate_command.cc eval_command.cc export_command.cc filter_command.cc import_command.cc
             merge_command.cc session_command.cc synth_command.cc triangulate_command.cc)
set(cli_learn train_command.cc infer_command.cc bench_command.cc demo_command.cc detect_command.cc
              pack_model_command.cc render_command.cc)
add_library(tripose_cli STATIC ${cli_base})
target_include_directories(tripose_cli PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(tripose_cli PUBLIC tripose_pipeline)
add_executable(tripose main.cc)
set_target_properties(tripose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
if(TRIPOSE_WITH_TORCH)
  add_library(tripose_cli_learn STATIC ${cli_learn})
  target_link_libraries(tripose_cli_learn PUBLIC tripose_cli tripose_pipeline_learn)
  target_link_libraries(tripose PRIVATE tripose_cli)
  target_compile_definitions(tripose PRIVATE TRIPOSE_WITH_LEARNING=1)
  add_executable(tripose-learn main.cc)
  target_compile_definitions(tripose-learn PRIVATE TRIPOSE_WITH_LEARNING=1 TRIPOSE_CLI_LEARN=1)
  # OpenBLAS first: Ceres/SuiteSparse pull in ATLAS's libf77blas (Debian's
  # libblas.so development link points at ATLAS), and the first library in the
  # link order that defines sgemm_ serves every BLAS call, LibTorch's included.
  # Measured: the full-size GRUA trained 2x faster with OpenBLAS's sgemm_.
  find_library(TRIPOSE_OPENBLAS NAMES openblas libopenblas.so.0
               PATHS /usr/lib/x86_64-linux-gnu/openblas-pthread /usr/lib/x86_64-linux-gnu)
  if(TRIPOSE_OPENBLAS)
    target_link_libraries(tripose-learn PRIVATE -Wl,--no-as-needed ${TRIPOSE_OPENBLAS} -Wl,--as-needed)
  endif()
  target_link_libraries(tripose-learn PRIVATE tripose_cli_learn)
  set_target_properties(tripose-learn PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  add_dependencies(tripose tripose-learn)
else()
  list(REMOVE_ITEM cli_learn detect_command.cc)  # render_command.cc stays: built into tripose
  target_sources(tripose_cli PRIVATE ${cli_learn})
  target_link_libraries(tripose PRIVATE tripose_cli)
endif()

# `tripose --help` and `tripose <command> --help` work for every command: each
# must print its usage and every flag's description (CLI11's "Options:").
if(BUILD_TESTING)
  add_test(NAME cli/help COMMAND tripose --help)
  set_tests_properties(cli/help PROPERTIES PASS_REGULAR_EXPRESSION "Commands:.*triangulate")
  set(tripose_commands import synth calibrate triangulate eval export filter merge session render demo)
  if(TRIPOSE_WITH_TORCH)
    list(APPEND tripose_commands train infer detect pack-model)
    # The built-in detector on the Pose2Sim demo's videos (skips without them).
    add_test(NAME cli/detect_pose2sim COMMAND bash ${CMAKE_SOURCE_DIR}/tests/cli/detect_pose2sim.sh
             $<TARGET_FILE:tripose> ${CMAKE_SOURCE_DIR} ${TRIPOSE_SHARED_DIR})
    set_tests_properties(cli/detect_pose2sim PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
    add_test(NAME cli/help_bench COMMAND tripose bench lifter --help)
    set_tests_properties(cli/help_bench PROPERTIES PASS_REGULAR_EXPRESSION "Usage: .*lifter.*Options:.*--threads")
  endif()
  foreach(cmd IN LISTS tripose_commands)
    add_test(NAME cli/help_${cmd} COMMAND tripose ${cmd} --help)
    set_tests_properties(cli/help_${cmd} PROPERTIES PASS_REGULAR_EXPRESSION "Usage: ${cmd}.*Options:.*--config")
  endforeach()
  # Integrity at the command line: empty --out, --config checks, ulimit -f,
  # folder locks, FIFOs (tests/cli/integrity.sh).
  add_test(NAME cli/integrity COMMAND bash ${CMAKE_SOURCE_DIR}/tests/cli/integrity.sh $<TARGET_FILE:tripose>)
  set_tests_properties(cli/integrity PROPERTIES TIMEOUT 300)
  add_test(NAME cli/unknown_command COMMAND tripose no-such-command)
  set_tests_properties(cli/unknown_command PROPERTIES WILL_FAIL TRUE)
endif()
