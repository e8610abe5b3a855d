cpfloc_add_test(build_tests
  SOURCES
    build_fixtures.cc
    build_options_test.cc
    model_builder_test.cc
    castle_build_test.cc
    build_command_test.cc
    merged_build_test.cc
    scene_placement_test.cc
  LIBS cpfloc_build cpfloc_colmap cpfloc_model cpfloc_index SQLite::SQLite3
       nlohmann_json::nlohmann_json)
# The CLI tests run the real binary: build it first and tell the tests where it is.
add_dependencies(build_tests cpfloc)
target_compile_definitions(build_tests PRIVATE CPFLOC_BINARY="$<TARGET_FILE:cpfloc>")
