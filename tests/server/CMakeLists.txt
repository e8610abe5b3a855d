cpfloc_add_test(server_tests
  SOURCES castle_models.cc grpc_test_client.cc server_config_test.cc model_manager_test.cc
          server_test.cc server_process_test.cc access_control_test.cc model_roots_test.cc
          security_test.cc connection_listener_test.cc heap_trimmer_test.cc ${PROJECT_SOURCE_DIR}/tests/client/child_process.cc
  LIBS cpfloc_server cpfloc_build cpfloc_features)
# The SIGTERM and security tests run the real binaries as child processes; python_client also
# runs the cpfloc tool (so a suite-only build, scripts/sanitize.sh, makes it too).
add_dependencies(server_tests cpfloc-server cpfloc-client cpfloc)
target_compile_definitions(server_tests PRIVATE
  CPFLOC_SERVER_BINARY="$<TARGET_FILE:cpfloc-server>"
  CPFLOC_CLIENT_BINARY="$<TARGET_FILE:cpfloc-client>"
  CPFLOC_SOURCE_TREE="${PROJECT_SOURCE_DIR}")
if(CPFLOC_SANITIZE MATCHES "undefined")
  target_compile_definitions(server_tests PRIVATE CPFLOC_UBSAN_VPTR=1)
endif()

# A client in another language: Python stubs generated from our .proto at test time. Debian's
# python3-grpcio / python3-grpc-tools live in /usr/bin/python3's path, which may differ from the
# first python3 on PATH; use the first interpreter that has them.
set(CPFLOC_GRPC_PYTHON "")
foreach(candidate /usr/bin/python3 python3)
  find_program(_cpfloc_python_${candidate} NAMES ${candidate})
  set(_python "${_cpfloc_python_${candidate}}")
  if(_python AND NOT CPFLOC_GRPC_PYTHON)
    execute_process(COMMAND ${_python} -c "import grpc, grpc_tools.protoc, numpy, cv2, pip"
                    RESULT_VARIABLE _has_grpc OUTPUT_QUIET ERROR_QUIET)
    if(_has_grpc EQUAL 0)
      set(CPFLOC_GRPC_PYTHON "${_python}")
    endif()
  endif()
endforeach()
if(CPFLOC_GRPC_PYTHON)
  add_test(NAME server_tests.python_client
           COMMAND ${CPFLOC_GRPC_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                   --server $<TARGET_FILE:cpfloc-server>
                   --cpfloc $<TARGET_FILE:cpfloc>
                   --proto-dir ${PROJECT_SOURCE_DIR}/proto
                   --package ${PROJECT_SOURCE_DIR}/client/python)
  set_tests_properties(server_tests.python_client PROPERTIES
    TIMEOUT 120 SKIP_RETURN_CODE 77
    ENVIRONMENT "CPFLOC_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
else()
  message(WARNING "python3 with grpc, grpc_tools, numpy, cv2 and pip not found (scripts/install_deps.sh: "
                  "python3-grpcio python3-grpc-tools python3-protobuf python3-numpy python3-opencv "
                  "python3-pip): the Python client test is not registered")
endif()

# Its own executable: it replaces the global operator new to see the largest allocation.
cpfloc_add_test(request_parsing_tests SOURCES request_parsing_test.cc LIBS cpfloc_server)
