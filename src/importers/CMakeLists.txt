# Readers of the paper's dataset formats (Bundler, NVM) into COLMAP text + database.
add_library(cpfloc_importers STATIC lowe_key_file.cc imported_scene.cc bundler_importer.cc nvm_importer.cc)
target_include_directories(cpfloc_importers PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_importers PUBLIC cpfloc_colmap cpfloc_util Eigen3::Eigen)
