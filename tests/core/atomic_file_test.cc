#include "core/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

namespace cubreach::files {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class AtomicFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cubreach-atomic-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(AtomicFile, WritesAndReplacesLeavingNoTemporary) {
  const fs::path p = dir_ / "model.json";
  WriteFileAtomically(p, "first");
  EXPECT_EQ(Slurp(p), "first");
  WriteFileAtomically(p, [](std::ostream& out) { out << "second " << 2; });
  EXPECT_EQ(Slurp(p), "second 2");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1) << "temporary files left behind";
}

TEST_F(AtomicFile, FailureKeepsTheOldFileAndNamesThePath) {
  const fs::path p = dir_ / "keep.txt";
  WriteFileAtomically(p, "old");
  // The target is a non-empty folder: the rename must fail, and the old content is not lost.
  const fs::path folder = dir_ / "folder";
  fs::create_directories(folder / "x");
  try {
    WriteFileAtomically(folder, "new");
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find(folder.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(folder / "x"));
  EXPECT_EQ(Slurp(p), "old");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 2) << "temporary files left behind";
}

TEST_F(AtomicFile, MissingFolderIsAClearError) {
  try {
    WriteFileAtomically(dir_ / "no" / "such" / "file", "x");
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/file"), std::string::npos) << e.what();
  }
}

TEST_F(AtomicFile, AppendKeepsEarlierRecords) {
  const fs::path p = dir_ / "data.txt";
  AppendDurably(p, "1 2\n");
  AppendDurably(p, "3 4\n");
  EXPECT_EQ(Slurp(p), "1 2\n3 4\n");
}

}  // namespace
}  // namespace cubreach::files
