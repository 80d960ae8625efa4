#pragma once

/// @file
/// Fresh temporary folders for tests, removed when the program's tests all passed (kept for a
/// look when one failed).

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

namespace cubreach::test_support {

namespace internal {
inline std::vector<std::filesystem::path>& TempDirs() {
  static std::vector<std::filesystem::path> dirs;
  return dirs;
}
class TempDirCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    if (!::testing::UnitTest::GetInstance()->Passed()) return;
    for (const std::filesystem::path& dir : TempDirs()) {
      std::error_code ignored;
      std::filesystem::remove_all(dir, ignored);
    }
  }
};
inline const bool kCleanupRegistered =
    (::testing::AddGlobalTestEnvironment(new TempDirCleanup), true);
}  // namespace internal

/// An empty folder /tmp/cubreach-PREFIX-PID-NAME (emptied if it existed).
inline std::filesystem::path FreshTempDir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("cubreach-" + prefix + "-" + std::to_string(::getpid()) + "-" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  internal::TempDirs().push_back(dir);
  return dir;
}

}  // namespace cubreach::test_support
