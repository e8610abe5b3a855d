# The compact model file: format, writer, memory-mapped loader with validation, typed views,
# inspection report. Owned by the model unit.
add_library(cpfloc_model STATIC
  array_checks.cc
  content_views.cc
  validation.cc
  model_writer.cc
  model.cc
  inspect.cc
  image_centre_index.cc
  image_point_index.cc)
target_include_directories(cpfloc_model PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_model PUBLIC cpfloc_util nlohmann_json::nlohmann_json Eigen3::Eigen)
