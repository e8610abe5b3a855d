cpfloc_add_test(eval_tests SOURCES pose_error_test.cc results_file_test.cc evaluation_test.cc plots_test.cc
                eval_cli_test.cc
                LIBS cpfloc_eval opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
# The CLI test runs the cpfloc binary.
add_dependencies(eval_tests cpfloc)
target_compile_definitions(eval_tests PRIVATE CPFLOC_BINARY="$<TARGET_FILE:cpfloc>")
