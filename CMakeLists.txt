# iCART Garage: top-level build.
#
# One library target per module; dependencies point one way:
#   control  <- sim (rig physics) <- experiment (in-process paper experiment)
#   control  <- robot_agent -> api
#   layout   <- planner <- server -> db, api
#   layout   <- sim
# control and planner know nothing of the server; the server knows nothing of
# the simulator. Third-party libraries (OMPL, FCL, SQLite, Beast) are linked
# PRIVATE and stay out of public headers.
cmake_minimum_required(VERSION 3.25)
project(icart_garage VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(ICART_WERROR "Treat warnings in our own code as errors" ON)
option(ICART_BUILD_TESTS "Build the GoogleTest suites" ON)
option(ICART_BUILD_BENCH "Build the benchmarks under bench/" ON)
set(ICART_SANITIZE "" CACHE STRING "Sanitizers for our code, e.g. address,undefined")
set(ICART_SANITIZE_O0 "" CACHE STRING "Folders whose targets are compiled at -O0 in a sanitized build, e.g. server;tests/api")
option(ICART_FUZZ "Build the libFuzzer targets under fuzz/ (clang)" OFF)
# Unity builds (up to 8 sources of a target compiled as one) save the
# repeated parsing of Asio, Beast, nlohmann-json and Eigen. In a fresh
# clone's CI: the sanitized build of the tests 1194 s of CPU without (605 s
# of wall), 786 s with (398 s); CI's Release build 837 s without (425 s),
# 733 s with (368 s). Turn it off for quick incremental rebuilds of one file.
option(ICART_UNITY_BUILD "Compile each target's sources in batches (CMAKE_UNITY_BUILD)" ON)
if(ICART_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
endif()

if(ICART_FUZZ)
  # Coverage instrumentation for every module the fuzz targets link.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(IcartDeps)
include(IcartTargets)

add_subdirectory(settings)
add_subdirectory(control)
add_subdirectory(layout)
add_subdirectory(hw)
add_subdirectory(sim)
add_subdirectory(experiment)
add_subdirectory(planner)
add_subdirectory(api)
add_subdirectory(db)
add_subdirectory(server)
add_subdirectory(robot_agent)
# Whole-garage tooling: the launcher and the demo start the programs above as processes.
add_subdirectory(launch)
add_subdirectory(demo)

if(ICART_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ICART_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(ICART_FUZZ)
  add_subdirectory(fuzz)
endif()
