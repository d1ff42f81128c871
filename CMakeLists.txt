cmake_minimum_required(VERSION 3.25)
project(springbok VERSION 0.1.0 LANGUAGES CXX)

# springbok: a CPU-only simulator and co-design stack for quadrupeds with parallel-elastic knees.
# Each top-level folder is one library target, springbok_<folder>; dependencies point only down
# tools -> design -> learning -> robots -> engine -> terrains (see DESIGN.md section 1).

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPRINGBOK_NATIVE "Compile for the host CPU (-march=native)" ON)
option(SPRINGBOK_BUILD_TESTS "Build the GoogleTest suites under tests/" ON)
option(SPRINGBOK_BUILD_BENCH "Build the Google Benchmark programs under bench/" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
# GCC 12 reports false -Wmaybe-uninitialized inside its own AVX-512 intrinsics headers when
# Eigen's fixed-size kernels are inlined with -march=native.
# Without -march=native, GCC notes that the engine's 4-lane leg vectors (engine/leg_lanes.h) are
# returned in memory rather than AVX registers (-Wpsabi): an ABI remark, not a problem.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized -Wno-psabi)
endif()
if(SPRINGBOK_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)

include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(terrains)
add_subdirectory(engine)
add_subdirectory(robots)
add_subdirectory(learning)
add_subdirectory(design)
add_subdirectory(tools)

if(SPRINGBOK_BUILD_TESTS OR SPRINGBOK_BUILD_BENCH)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)  # also provides the test-support libraries the benchmarks use
endif()

if(SPRINGBOK_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
