# cpfloc-server: the gRPC daemon. Generated gRPC code lives in cpfloc_proto (proto/); the
# translation units that include it are the services, the server and request conversion.
find_package(Boost 1.74 REQUIRED)
find_package(yaml-cpp CONFIG REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of the access tokens (Debian's gRPC links it anyway)

add_library(cpfloc_server STATIC
  grpc_status.cc
  model_spec.cc
  model_roots.cc
  mapped_bytes_budget.cc
  model_loader.cc
  model_manager.cc
  model_repository.cc
  server_config.cc
  access_tokens.cc
  access_control.cc
  client_in_flight_limiter.cc
  worker_pool.cc
  server_metrics.cc
  metrics_http_server.cc
  descriptor_limit.cc
  connection_listener.cc
  listener_watchdog.cc
  heap_trimmer.cc
  model_file_watcher.cc
  request_parsing.cc
  request_conversion.cc
  stream_prior.cc
  localization_service.cc
  model_admin_service.cc
  tls_credentials.cc
  localization_server.cc)
target_include_directories(cpfloc_server PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
target_link_libraries(cpfloc_server PUBLIC cpfloc_proto cpfloc_pipeline cpfloc_geometry cpfloc_model
                      cpfloc_util gRPC::grpc++ gRPC::grpc++_reflection Boost::headers yaml-cpp
                      spdlog::spdlog OpenSSL::Crypto Threads::Threads)

add_executable(cpfloc-server server_main.cc)
target_link_libraries(cpfloc-server PRIVATE cpfloc_server CLI11::CLI11)
