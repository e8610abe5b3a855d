cpfloc_add_test(index_tests
  SOURCES
    distance_kernels_test.cc
    hamming_embedding_test.cc
    quantizer_test.cc
    vocabulary_training_test.cc
    test_data.cc
  LIBS cpfloc_index SQLite::SQLite3)
