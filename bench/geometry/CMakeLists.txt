add_executable(solvers_bench solvers_bench.cc)
target_include_directories(solvers_bench PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
find_package(opengv CONFIG REQUIRED)
target_link_libraries(solvers_bench PRIVATE cpfloc_geometry benchmark::benchmark opengv)
