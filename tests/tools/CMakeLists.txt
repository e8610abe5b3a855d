# The cpfloc binary as a child process: --json output, refused options, builds killed or out of
# space.
cpfloc_add_test(tools_tests
  SOURCES cpfloc_command_test.cc ../client/child_process.cc
  LIBS cpfloc_util nlohmann_json::nlohmann_json)
add_dependencies(tools_tests cpfloc)
target_compile_definitions(tools_tests PRIVATE CPFLOC_BINARY="$<TARGET_FILE:cpfloc>")
