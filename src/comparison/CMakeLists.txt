# Several localization methods on the same queries: method variants as data, the multi-method
# runner, per-stage correct-match analysis, query degradation and breaking-point curve reports
# (`cpfloc compare`, `cpfloc ablation`, `cpfloc methods`, `cpfloc curves`).
add_library(cpfloc_comparison STATIC
  method_variant.cc
  method_runner.cc
  stage_analysis.cc
  query_degradation.cc
  curve_record.cc
  curve_report.cc)
target_include_directories(cpfloc_comparison PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_comparison PUBLIC cpfloc_baseline cpfloc_pipeline cpfloc_features
                      cpfloc_eval cpfloc_synth cpfloc_model cpfloc_colmap cpfloc_util
                      nlohmann_json::nlohmann_json)
