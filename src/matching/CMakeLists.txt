# Query <-> inverted-file matching (METHOD.md step 2) and the bilateral Hamming ratio test (step 3).
add_library(cpfloc_matching STATIC inverted_file_matcher.cc hamming_ratio_test.cc point_order.cc)
target_include_directories(cpfloc_matching PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_matching PUBLIC cpfloc_util Threads::Threads)
