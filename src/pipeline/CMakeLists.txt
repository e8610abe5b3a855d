add_library(cpfloc_pipeline STATIC localizer_options.cc query.cc localizer.cc result_json.cc option_overrides.cc
            pose_finalization.cc principal_focal_length.cc auxiliary_pose.cc geometry_filter.cc final_pose.cc location_prior.cc
            prior_file.cc)
target_include_directories(cpfloc_pipeline PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_pipeline PUBLIC cpfloc_filtering cpfloc_matching cpfloc_geometry
                      cpfloc_index cpfloc_model cpfloc_util Eigen3::Eigen nlohmann_json::nlohmann_json)
