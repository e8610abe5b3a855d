add_library(cpfloc_features STATIC sift_extractor.cc query_source.cc)
target_include_directories(cpfloc_features PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_features PUBLIC cpfloc_colmap cpfloc_pipeline cpfloc_util ${OpenCV_LIBS})
