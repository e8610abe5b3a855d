cpfloc_add_test(filtering_tests
  SOURCES
    cascade_options_test.cc
    feature_scoring_test.cc
    image_voting_test.cc
    visibility_selection_test.cc
    two_step_selection_test.cc
    spatial_reconfiguration_test.cc
    filter_cascade_test.cc
    prior_region_matching_test.cc
    match_visibility_test.cc
  LIBS cpfloc_filtering)
