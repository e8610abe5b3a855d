add_executable(localize_bench localize_bench.cc work_floor.cc)
target_link_libraries(localize_bench PRIVATE cpfloc_pipeline cpfloc_baseline cpfloc_features cpfloc_eval
                      cpfloc_colmap nlohmann_json::nlohmann_json)
add_executable(focal_sweep focal_sweep.cc)
target_link_libraries(focal_sweep PRIVATE cpfloc_pipeline cpfloc_features cpfloc_eval cpfloc_colmap)
