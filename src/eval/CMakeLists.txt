add_library(cpfloc_eval STATIC pose_error.cc results_file.cc diagnostics_file.cc evaluation.cc plots.cc)
target_include_directories(cpfloc_eval PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_eval PUBLIC Eigen3::Eigen cpfloc_colmap cpfloc_util nlohmann_json::nlohmann_json
                      PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
