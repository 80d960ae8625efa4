cmake_minimum_required(VERSION 3.25)
project(cubreach VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Vision-guided reaching for the iCub arm: babbling, ANFIS forward model, visual servoing")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CUBREACH_WERROR "Treat compiler warnings as errors" OFF)
option(CUBREACH_BUILD_TESTS "Build the unit and integration tests" ON)
option(CUBREACH_BUILD_BENCH "Build the benchmarks" ON)
option(CUBREACH_BUILD_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
set(CUBREACH_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")

include(GNUInstallDirs)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(CubreachCompilerCache)
include(CubreachDependencies)
include(CubreachTargets)

# Bottom-up: every folder only links folders listed before it.
add_subdirectory(core)
add_subdirectory(rt)
add_subdirectory(hal)
add_subdirectory(kinematics)
add_subdirectory(drivers)
add_subdirectory(vision)
add_subdirectory(control)
add_subdirectory(sim)
add_subdirectory(apps)

if(CUBREACH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CUBREACH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(CUBREACH_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

include(CubreachInstall)
