cmake_minimum_required(VERSION 3.25)
project(FlowINDI
  VERSION 0.1.0
  DESCRIPTION "INDI-based optical-flow control for flying robots over Fast DDS"
  LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(FLOWINDI_BUILD_TESTS "Build unit, integration and hil tests" ON)
option(FLOWINDI_BUILD_BENCHMARKS "Build the bench_* binaries" ON)
option(FLOWINDI_ONBOARD_ONLY
  "Build only the onboard set (runtime, vision, estimator, controller, hal), e.g. for armhf" OFF)

find_program(FLOWINDI_CCACHE ccache)
if(FLOWINDI_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${FLOWINDI_CCACHE})
endif()

# Everything the project produces lands in one tree, laid out like an install, so binaries find
# their data (profiles, configs, scripts) relative to themselves in the build and once installed.
set(FLOWINDI_STAGE_DIR ${CMAKE_BINARY_DIR})
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${FLOWINDI_STAGE_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${FLOWINDI_STAGE_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${FLOWINDI_STAGE_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(FlowindiHelpers)
include(FlowindiSanitizers)

find_package(Threads REQUIRED)
find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d video videoio imgcodecs)
find_package(Protobuf 3.21 REQUIRED)
find_package(CLI11 REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)
# DDS Security: the runtime checks a participant's certificates and signed documents.
find_package(OpenSSL REQUIRED)
if(NOT FLOWINDI_ONBOARD_ONLY)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode>=0.16)
  # The ground station's MCAP files (zstd) and its Foxglove bridge (OpenSSL's SHA-1, found
  # above, for the WebSocket handshake, nlohmann-json for the protocol's JSON).
  pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
  find_package(nlohmann_json 3 REQUIRED)
endif()

if(FLOWINDI_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()
if(FLOWINDI_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

add_subdirectory(idl)
add_subdirectory(components)
add_subdirectory(hal)
if(NOT FLOWINDI_ONBOARD_ONLY)
  add_subdirectory(simulation)
  add_subdirectory(ground_station)
endif()
add_subdirectory(deploy)
if(FLOWINDI_BUILD_TESTS OR FLOWINDI_BUILD_BENCHMARKS OR FLOWINDI_FUZZ)
  add_subdirectory(tests)
endif()
