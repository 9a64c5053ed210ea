cmake_minimum_required(VERSION 3.18)
# C is needed: PCL pulls VTK's config, which needs MPI::MPI_C (DESIGN.md §7).
project(cmx VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CMX_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CMX_BUILD_TESTS "Build the GoogleTest suite (./test.sh turns it on)" OFF)
option(CMX_BUILD_BENCH "Build the Google Benchmark micro-benchmarks (./test.sh turns it on)" OFF)

option(CMX_FUZZ "Build the libFuzzer targets in tests/fuzz (clang; instruments the whole build)" OFF)

if(CMX_SANITIZE OR CMX_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CMX_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# System packages only (Debian 12), no FetchContent.
find_package(MPI REQUIRED COMPONENTS C)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenCV REQUIRED COMPONENTS core imgproc video features2d)
find_package(PNG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(embree 3 REQUIRED)
find_package(Ceres REQUIRED)
find_package(PCL REQUIRED COMPONENTS common sample_consensus segmentation)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
find_path(SPECTRA_INCLUDE_DIR Spectra/GenEigsSolver.h REQUIRED)

# Warnings for our own targets only (PRIVATE), never leaked to users.
function(cmx_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-unknown-pragmas)
endfunction()

# The commit the binary was built from, for result.json and report headers: regenerated at
# every build (cmake/commit_stamp.cmake), so incremental builds do not report a stale one.
set(CMX_GENERATED_DIR ${CMAKE_BINARY_DIR}/generated)
add_custom_target(cmx_commit_stamp
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMX_GENERATED_DIR}/cmx_commit.h
          -P ${CMAKE_SOURCE_DIR}/cmake/commit_stamp.cmake
  BYPRODUCTS ${CMX_GENERATED_DIR}/cmx_commit.h
  COMMENT "commit stamp")

add_subdirectory(src)
add_subdirectory(synth)
add_subdirectory(eval)
add_subdirectory(src/render)
add_subdirectory(src/app)

if(CMX_BUILD_TESTS OR CMX_BUILD_BENCH)
  add_subdirectory(tests/support)
endif()
if(CMX_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(CMX_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(CMX_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
