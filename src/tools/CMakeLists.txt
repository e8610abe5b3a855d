# The cpfloc command-line tool. CLI11 is included by cpfloc_main.cc only.
add_executable(cpfloc cpfloc_main.cc build_command.cc synth_command.cc localize_command.cc
               eval_command.cc compare_command.cc methods_command.cc import_command.cc)
target_include_directories(cpfloc PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc PRIVATE cpfloc_build cpfloc_model cpfloc_synth cpfloc_pipeline cpfloc_features
                      cpfloc_eval cpfloc_baseline cpfloc_comparison cpfloc_importers CLI11::CLI11 nlohmann_json::nlohmann_json)
