# Owned by the colmap unit: COLMAP sparse models (text + binary), the SQLite feature database,
# hloc query lists and pose files.
add_library(cpfloc_colmap STATIC
  camera_model.cc
  text_io.cc
  reconstruction_checks.cc
  reconstruction_text.cc
  reconstruction_binary.cc
  reconstruction_io.cc
  database.cc
  query_list.cc
  pose_file.cc)
target_include_directories(cpfloc_colmap PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_colmap PUBLIC cpfloc_util Eigen3::Eigen PRIVATE SQLite::SQLite3)
