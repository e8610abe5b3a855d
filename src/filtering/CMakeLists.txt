# Feature-, visibility-wise filtering and QSR (METHOD.md steps 4-8) and the cascade driver (2-8).
add_library(cpfloc_filtering STATIC
  cascade_options.cc
  gaussian_weight.cc
  feature_scoring.cc
  image_voting.cc
  visibility_selection.cc
  two_step_selection.cc
  spatial_reconfiguration.cc
  prior_region_matching.cc
  match_visibility.cc
  filter_cascade.cc)
target_include_directories(cpfloc_filtering PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_filtering PUBLIC cpfloc_matching cpfloc_model cpfloc_util)
