add_executable(quantizer_bench quantizer_bench.cc)
target_link_libraries(quantizer_bench PRIVATE cpfloc_index SQLite::SQLite3 benchmark::benchmark)
