# Benchmarks: programs that print figures (Google Benchmark or plain CLIs). Not run by ctest.
# bench/<folder>/CMakeLists.txt adds executables named <something>_bench.
find_package(benchmark REQUIRED)
foreach(dir index model matching filtering geometry pipeline build server)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
