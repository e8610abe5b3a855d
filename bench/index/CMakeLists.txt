add_executable(quantizer_bench quantizer_bench.cc)
target_link_libraries(quantizer_bench PRIVATE cpfloc_index SQLite::SQLite3 benchmark::benchmark)
# ../shared/datasets beside the checkout, overridable with $CPFLOC_DATASETS at run time.
target_compile_definitions(quantizer_bench PRIVATE
                           CPFLOC_DEFAULT_DATASETS="${PROJECT_SOURCE_DIR}/../shared/datasets")
