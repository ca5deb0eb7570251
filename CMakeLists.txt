# histpol: history-aware visuomotor policy learning via point tracking, in C++20.
cmake_minimum_required(VERSION 3.25)
project(histpol VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(HISTPOL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HISTPOL_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(HISTPOL_NATIVE "Tune for the build machine (-march=native)" ON)

# ccache, when installed, lets several build directories of one checkout share compiled objects.
find_program(HISTPOL_CCACHE ccache)
if(HISTPOL_CCACHE)
  set(CMAKE_C_COMPILER_LAUNCHER "${HISTPOL_CCACHE}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${HISTPOL_CCACHE}")
endif()

if(HISTPOL_NATIVE)
  add_compile_options($<$<CONFIG:Release>:-march=native>)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio video calib3d)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)
# PCL's config pulls in VTK, which links MPI: find MPI's C component first (Debian 12).
find_package(MPI COMPONENTS C)
find_package(PCL 1.12 QUIET COMPONENTS common kdtree search sample_consensus segmentation filters)
find_package(Ceres QUIET)

set(HISTPOL_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "Reference material (real sample data); tests skip what is missing")

# Declares that the `histpol` executable links `target`.
function(histpol_cli_library target)
  set_property(GLOBAL APPEND PROPERTY HISTPOL_CLI_LIBS ${target})
endfunction()

add_subdirectory(libcore)
add_subdirectory(formats)
add_subdirectory(trainers)
add_subdirectory(cli)

if(HISTPOL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
