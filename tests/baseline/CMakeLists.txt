cpfloc_add_test(baseline_tests SOURCES full_descriptor_test.cc
                LIBS cpfloc_baseline cpfloc_build cpfloc_features cpfloc_eval cpfloc_pipeline)
# The compare / ablation tests run the cpfloc binary.
add_dependencies(baseline_tests cpfloc)
target_compile_definitions(baseline_tests PRIVATE CPFLOC_BINARY="$<TARGET_FILE:cpfloc>")
