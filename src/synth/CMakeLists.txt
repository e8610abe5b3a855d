# Owned by the synth unit: `cpfloc synth`, synthetic COLMAP reconstructions + feature databases +
# queries with exact poses, for scale and accuracy tests.
add_library(cpfloc_synth STATIC
  synth_options.cc
  descriptor_source.cc
  descriptor_source_loader.cc
  city_layout.cc
  scene_generator.cc
  trajectory.cc
  synth_writer.cc)
target_include_directories(cpfloc_synth PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_synth PUBLIC cpfloc_colmap cpfloc_util Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
