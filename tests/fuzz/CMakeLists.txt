# libFuzzer targets, one per input the project parses. With -DCPFLOC_FUZZ=ON (clang) each links
# libFuzzer's main; fuzz_seeds (normal build) writes their seed corpora from the castle data set
# (scripts/fuzz.sh runs it all). In the normal build, every target that has inputs under
# regressions/<target>/ (inputs that once crashed it) is built with a replay main and run by
# ctest, so each crash found stays a regression test.
set(CPFLOC_FUZZ_TARGETS localize_request model_file colmap_text colmap_binary feature_database query_list
    pose_file server_config)
set(CPFLOC_FUZZ_LIBS_localize_request cpfloc_server cpfloc_build)
set(CPFLOC_FUZZ_LIBS_model_file cpfloc_model)
set(CPFLOC_FUZZ_LIBS_colmap_text cpfloc_colmap)
set(CPFLOC_FUZZ_LIBS_colmap_binary cpfloc_colmap)
set(CPFLOC_FUZZ_LIBS_feature_database cpfloc_colmap)
set(CPFLOC_FUZZ_LIBS_query_list cpfloc_colmap)
set(CPFLOC_FUZZ_LIBS_pose_file cpfloc_colmap)
set(CPFLOC_FUZZ_LIBS_server_config cpfloc_server)

foreach(target ${CPFLOC_FUZZ_TARGETS})
  if(CPFLOC_FUZZ)
    set(name ${target}_fuzz)
    add_executable(${name} ${target}_fuzz.cc)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    file(GLOB regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target}/*)
    if(NOT regressions)
      continue()
    endif()
    set(name ${target}_replay)
    add_executable(${name} ${target}_fuzz.cc fuzz_replay_main.cc)
    add_test(NAME fuzz_regressions.${target}
             COMMAND ${name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
    set_tests_properties(fuzz_regressions.${target} PROPERTIES
      ENVIRONMENT "CPFLOC_SOURCE_DIR=${PROJECT_SOURCE_DIR}" TIMEOUT 600)
  endif()
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${CPFLOC_FUZZ_LIBS_${target}})
endforeach()

# The seed writer needs no instrumentation: the normal build makes it on demand
# (scripts/fuzz.sh builds it there, where the libraries it needs are already compiled).
if(NOT CPFLOC_FUZZ)
  add_executable(fuzz_seeds EXCLUDE_FROM_ALL fuzz_seeds.cc)
  target_include_directories(fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_seeds PRIVATE cpfloc_build cpfloc_client cpfloc_features cpfloc_colmap)
endif()
