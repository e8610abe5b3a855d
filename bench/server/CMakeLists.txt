# transport_bench: the gRPC transport floor of a Localize call (docs/BENCHMARKS.md, "Server").
find_package(Boost 1.74 REQUIRED)
add_executable(transport_bench transport_bench.cc)
target_link_libraries(transport_bench PRIVATE cpfloc_server cpfloc_client cpfloc_features cpfloc_colmap
                      Boost::headers)
