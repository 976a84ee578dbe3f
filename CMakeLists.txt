cmake_minimum_required(VERSION 3.25)
project(kdsm VERSION 0.1.0 LANGUAGES CXX)

# kdsm: skinned tetrahedral parameterization of 3-D space for neural-network cloth.
# Layout and naming: ../shared/STYLE.md. Pipeline: ../shared/DESIGN.md.

option(KDSM_VULKAN "Build the Vulkan compute backend" ON)
option(KDSM_WITH_TETGEN "Build the TetGen mesher (AGPL-3: a binary built with it is AGPL)" OFF)
option(KDSM_WITH_TORCH "Build network training (kdsm train) with libtorch" ON)
option(KDSM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(KDSM_BUILD_FUZZ "Build the libFuzzer targets of the readers (clang; scripts/fuzz.sh)" OFF)
option(KDSM_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(KDSM_NATIVE "Compile for the build machine's CPU (-march=native)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(KDSM_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TinyGLTF REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
# Debian installs OpenVDB's CMake module here; it also needs libboost-iostreams-dev.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenMesh REQUIRED)
# SuiteSparse's CHOLMOD (Debian libsuitesparse-dev, no CMake package in 5.12): the KDSM's
# harmonic weights (src/skinning/tet_weights.cpp).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
if(KDSM_WITH_TORCH)
  # Debian's libtorch-dev (1.13); its flags carry the C++11 ABI define.
  find_package(Torch REQUIRED)
endif()

if(KDSM_VULKAN)
  find_package(Vulkan REQUIRED)
  find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
endif()

include(cmake/EmbedShaders.cmake)

add_subdirectory(base)
add_subdirectory(kernels)
add_subdirectory(src)

if(KDSM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(KDSM_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(KDSM_BUILD_FUZZ OR KDSM_BUILD_TESTS)
  add_subdirectory(fuzz)
endif()
