cpfloc_add_test(synth_tests
  SOURCES synth_options_test.cc descriptor_source_test.cc scene_generator_test.cc
          synth_writer_test.cc
  LIBS cpfloc_synth cpfloc_colmap)
