cpfloc_add_test(client_tests
  SOURCES retry_policy_test.cc latency_stats_test.cc load_report_test.cc request_conversion_test.cc
          results_file_test.cc query_inputs_test.cc child_process.cc child_process_test.cc
          client_end_to_end_test.cc
  LIBS cpfloc_client cpfloc_build cpfloc_eval)
# The end-to-end tests run the real server and client binaries as child processes.
add_dependencies(client_tests cpfloc-server cpfloc-client)
target_compile_definitions(client_tests PRIVATE
  CPFLOC_SERVER_BINARY="$<TARGET_FILE:cpfloc-server>"
  CPFLOC_CLIENT_BINARY="$<TARGET_FILE:cpfloc-client>")
