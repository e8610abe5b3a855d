# deploy/: the Kubernetes manifests' invariants (parsed with yaml-cpp, the server config with the
# server's own parser) and a real cluster behind HAProxy on 127.0.0.1 (scripts/cluster_demo.py
# --quick: 3 replicas, 2 shards, routing, a not-ready replica, SIGKILL under load).
cpfloc_add_test(deploy_tests
  SOURCES manifests_test.cc
  LIBS cpfloc_server yaml-cpp)
target_compile_definitions(deploy_tests PRIVATE CPFLOC_SOURCE_TREE="${PROJECT_SOURCE_DIR}")

# Debian's python3-grpcio lives in /usr/bin/python3's path; the script needs only the standard
# library and uses grpc for the metadata checks when it is there.
find_program(CPFLOC_DEPLOY_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT CPFLOC_DEPLOY_PYTHON)
  find_program(CPFLOC_DEPLOY_PYTHON NAMES python3)
endif()
if(CPFLOC_DEPLOY_PYTHON)
  add_test(NAME deploy_tests.haproxy_cluster
           COMMAND ${CPFLOC_DEPLOY_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/cluster_demo.py --quick
                   --build-dir ${CMAKE_BINARY_DIR})
  set_tests_properties(deploy_tests.haproxy_cluster PROPERTIES
    TIMEOUT 600 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
    ENVIRONMENT "CPFLOC_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
