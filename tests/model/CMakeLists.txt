cpfloc_add_test(model_tests
  SOURCES
    model_fixtures.cc
    array_checks_test.cc
    model_roundtrip_test.cc
    model_corruption_test.cc
    model_writer_test.cc
    inspect_test.cc
    image_centre_index_test.cc
    image_point_index_test.cc
  LIBS cpfloc_model)
