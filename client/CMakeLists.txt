# cpfloc-client: the command-line client of cpfloc-server (localize, replay, load, models, and
# the admin verbs load / unload / reload --admin).
# Generated gRPC code comes from cpfloc_proto (proto/); only request_conversion.cc and
# localization_client.cc include it, and CLI11 only client_main.cc.
find_package(gRPC CONFIG REQUIRED)

add_library(cpfloc_client STATIC
  connection_options.cc
  retry_policy.cc
  latency_stats.cc
  load_report.cc
  remote_result.cc
  request_conversion.cc
  localization_client.cc
  results_file.cc
  query_inputs.cc
  localize_tool.cc
  replay_tool.cc
  load_tool.cc
  model_admin_tool.cc)
target_include_directories(cpfloc_client PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
target_link_libraries(cpfloc_client
  PUBLIC cpfloc_proto cpfloc_features cpfloc_colmap cpfloc_geometry cpfloc_util Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE gRPC::grpc++ spdlog::spdlog Threads::Threads)

add_executable(cpfloc-client client_main.cc)
target_link_libraries(cpfloc-client PRIVATE cpfloc_client CLI11::CLI11)
