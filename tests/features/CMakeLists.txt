cpfloc_add_test(features_tests
  SOURCES
    sift_extractor_test.cc
    query_source_test.cc
    # The castle model and pose-error helpers of the pipeline tests (the JPEG -> pose test).
    ${PROJECT_SOURCE_DIR}/tests/pipeline/castle_test_data.cc
  LIBS cpfloc_features cpfloc_pipeline cpfloc_build cpfloc_colmap SQLite::SQLite3 GTest::gmock)
target_compile_definitions(features_tests PRIVATE
                           CPFLOC_TEST_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/model_cache")
