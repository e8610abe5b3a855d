cpfloc_add_test(matching_tests
  SOURCES inverted_file_matcher_test.cc hamming_ratio_test_test.cc point_order_test.cc
  LIBS cpfloc_matching)
