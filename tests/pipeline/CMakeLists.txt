cpfloc_add_test(pipeline_tests
  SOURCES
    castle_test_data.cc
    localizer_castle_test.cc
    localizer_south_building_test.cc
    localizer_merged_map_test.cc
    localizer_paper_preset_test.cc
    paper_focal_diagnosis_test.cc
    localizer_input_test.cc
    localizer_threads_test.cc
    localizer_diagnostics_test.cc
    localizer_ablation_test.cc
    principal_focal_length_test.cc
    final_pose_test.cc
    localize_cli_test.cc
    localizer_prior_test.cc
    location_prior_test.cc
  LIBS cpfloc_pipeline cpfloc_features cpfloc_build cpfloc_colmap GTest::gmock)
# The CLI test runs the cpfloc binary.
add_dependencies(pipeline_tests cpfloc)
# The castle model is built once per test binary and cached here (castle_test_data.cc).
target_compile_definitions(pipeline_tests PRIVATE CPFLOC_BINARY="$<TARGET_FILE:cpfloc>"
                           CPFLOC_TEST_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/model_cache")
