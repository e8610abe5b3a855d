cpfloc_add_test(colmap_tests
  SOURCES
    camera_model_test.cc
    reconstruction_io_test.cc
    reconstruction_errors_test.cc
    database_test.cc
    query_list_test.cc
    pose_file_test.cc
  LIBS cpfloc_colmap SQLite::SQLite3)
