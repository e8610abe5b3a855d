# Model file benchmarks (plain programs printing figures). Owned by the model unit.
add_executable(open_bench open_bench.cc)
target_link_libraries(open_bench PRIVATE cpfloc_model)
