cpfloc_add_test(geometry_tests
  SOURCES camera_model_test.cc p3p_test.cc p4pf_test.cc ransac_test.cc pose_refinement_test.cc
  LIBS cpfloc_geometry)
