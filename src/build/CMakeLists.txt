add_library(cpfloc_build STATIC build_options.cc map_observations.cc model_builder.cc reused_vocabulary.cc
            scene_placement.cc)
target_include_directories(cpfloc_build PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_build PUBLIC cpfloc_colmap cpfloc_index cpfloc_model cpfloc_util
                      nlohmann_json::nlohmann_json Eigen3::Eigen)
