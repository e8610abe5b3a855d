add_library(cpfloc_eval STATIC pose_error.cc)
target_include_directories(cpfloc_eval PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_eval PUBLIC Eigen3::Eigen)
