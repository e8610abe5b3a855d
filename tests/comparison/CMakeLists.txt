cpfloc_add_test(comparison_tests
  SOURCES method_variant_test.cc query_degradation_test.cc curve_record_test.cc method_runner_test.cc
  LIBS cpfloc_comparison cpfloc_build cpfloc_synth opencv_core opencv_imgcodecs)
