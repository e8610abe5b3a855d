# The full-descriptor (Active-Search-style) baseline the paper compares memory against.
add_library(cpfloc_baseline STATIC full_descriptor_model.cc full_descriptor_localizer.cc)
target_include_directories(cpfloc_baseline PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_baseline PUBLIC cpfloc_build cpfloc_colmap cpfloc_index cpfloc_model
                      cpfloc_pipeline cpfloc_geometry cpfloc_util Eigen3::Eigen)
