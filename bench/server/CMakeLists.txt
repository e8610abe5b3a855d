# transport_bench: the gRPC transport floor of a Localize call (docs/BENCHMARKS.md, "Server").
find_package(Boost 1.74 REQUIRED)
add_executable(transport_bench transport_bench.cc)
target_link_libraries(transport_bench PRIVATE cpfloc_server cpfloc_client cpfloc_features cpfloc_colmap
                      Boost::headers)
# auth_bench: the per-call cost of token lookup, the per-client slot and message escaping.
add_executable(auth_bench auth_bench.cc)
target_link_libraries(auth_bench PRIVATE cpfloc_server benchmark::benchmark)
# request_parsing_bench: the bounded LocalizeRequest parse against gRPC's default deserializer.
add_executable(request_parsing_bench request_parsing_bench.cc)
target_link_libraries(request_parsing_bench PRIVATE cpfloc_server benchmark::benchmark)
# core_sharing_bench: what two busy cores cost each other (ALU vs dependent memory reads).
add_executable(core_sharing_bench core_sharing_bench.cc)
target_link_libraries(core_sharing_bench PRIVATE cpfloc_util Threads::Threads)
