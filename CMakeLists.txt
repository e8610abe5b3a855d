cmake_minimum_required(VERSION 3.22)
project(cpfloc VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# One -march for the whole build. x86-64-v2 gives popcnt and SSE4.2 (CRC32C) and keeps Eigen's
# 16-byte alignment, which is what Debian's prebuilt OpenGV was compiled with. Hot kernels that
# profit from AVX2 use function-level target attributes instead of a wider -march.
set(CPFLOC_MARCH "x86-64-v2" CACHE STRING "Value passed to -march for every target")
add_compile_options(-march=${CPFLOC_MARCH} -Wall -Wextra -Wpedantic -Wno-unused-parameter)

option(CPFLOC_BUILD_TESTS "Build the test suite" ON)
option(CPFLOC_BUILD_SERVER "Build the gRPC server and client" ON)
option(CPFLOC_BUILD_BENCHMARKS "Build the benchmarks" ON)
# Sanitizers (scripts/sanitize.sh): a comma list of address, undefined, thread, in a separate
# build directory. Undefined behaviour aborts (no recovery), so a finding fails its test.
set(CPFLOC_SANITIZE "" CACHE STRING "Sanitizers to build with: address, undefined, thread (comma list)")
if(CPFLOC_SANITIZE)
  add_compile_options(-fsanitize=${CPFLOC_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${CPFLOC_SANITIZE})
  if(CPFLOC_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
# libFuzzer targets (tests/fuzz): a separate build directory compiled with clang, everything
# instrumented (ASan + UBSan + coverage); tests and benchmarks are not built there.
option(CPFLOC_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(CPFLOC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CPFLOC_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  set(CPFLOC_BUILD_TESTS OFF CACHE BOOL "" FORCE)
  set(CPFLOC_BUILD_BENCHMARKS OFF CACHE BOOL "" FORCE)
  add_compile_options(-g -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d imgcodecs calib3d flann)
find_package(spdlog CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Version string baked into models' provenance and --version output.
add_compile_definitions(CPFLOC_VERSION_STRING="${PROJECT_VERSION}")

add_subdirectory(src)
if(CPFLOC_BUILD_SERVER)
  add_subdirectory(proto)
  add_subdirectory(server)
  add_subdirectory(client)
endif()
if(CPFLOC_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(CPFLOC_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(CPFLOC_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
