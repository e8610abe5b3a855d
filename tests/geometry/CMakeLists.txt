# OpenGV is an independent oracle for our P3P (opengv_oracle_test.cc), used by tests only.
find_package(opengv CONFIG REQUIRED)
cpfloc_add_test(geometry_tests
  SOURCES camera_model_test.cc p3p_test.cc p4pf_test.cc ransac_test.cc pose_refinement_test.cc
          solver_stress_test.cc opengv_oracle_test.cc
  LIBS cpfloc_geometry opengv)
