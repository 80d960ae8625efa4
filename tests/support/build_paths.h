#pragma once

/// @file
/// Where this build tree's sources and programs are, for the tests and benchmarks.
///
/// They are defined in a file that CMake generates in each build tree (cubreach_build_paths,
/// cmake/CubreachTargets.cmake) rather than passed as -D flags: a source that uses them then
/// compiles to the same object in every clone, so the compiler cache hits
/// (cmake/CubreachCompilerCache.cmake).

namespace cubreach::build_paths {
extern const char kSourceDir[];     ///< the source tree
extern const char kCubreachExe[];   ///< the `cubreach` program of this build
extern const char kCubreachdExe[];  ///< the `cubreachd` program of this build
}  // namespace cubreach::build_paths

#define CUBREACH_SOURCE_DIR ::cubreach::build_paths::kSourceDir
#define CUBREACH_EXE ::cubreach::build_paths::kCubreachExe
#define CUBREACHD_EXE ::cubreach::build_paths::kCubreachdExe
