// Reading files that someone else named (core/bounded_file.h), against a real file tree:
// devices, FIFOs, links, directories, large files, and names that try to leave their folder.

#include "core/bounded_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "core/config_schema.h"
#include "tests/support/error_of.h"
#include "tests/support/temp_dir.h"

namespace cubreach::files {
namespace {

namespace fs = std::filesystem;

using test_support::ErrorOf;

class Tree : public ::testing::Test {
 protected:
  void SetUp() override {
    root = test_support::FreshTempDir(
        "bounded", ::testing::UnitTest::GetInstance()->current_test_info()->name());
    base = root / "targets";
    fs::create_directories(base / "sub");
    std::ofstream(base / "pose.yaml") << "joints_deg: [1, 2, 3, 4, 5, 6]\n";
    std::ofstream(base / "sub" / "deep.yaml") << "deep: 1\n";
    std::ofstream(root / "secret") << "root:*:19000:0:99999:7:::\n";
  }
  fs::path root, base;
};

TEST_F(Tree, ReadsARegularFileByANameRelativeToItsFolderOrAbsoluteInsideIt) {
  fs::path resolved;
  EXPECT_EQ(ReadRegularFileBeneath(base, "pose.yaml", 1024, &resolved),
            "joints_deg: [1, 2, 3, 4, 5, 6]\n");
  EXPECT_EQ(resolved, base / "pose.yaml");
  EXPECT_EQ(ReadRegularFileBeneath(base, base / "sub" / "deep.yaml", 1024), "deep: 1\n");
  EXPECT_EQ(ReadRegularFileBeneath(base, "./sub/./deep.yaml", 1024), "deep: 1\n");
  EXPECT_EQ(ReadRegularFile(base / "pose.yaml", 1024), "joints_deg: [1, 2, 3, 4, 5, 6]\n");
}

TEST_F(Tree, NamesOutsideTheFolderAreRefusedWithoutReadingThem) {
  for (const fs::path& name :
       {fs::path("/etc/shadow"), fs::path("/etc/passwd"), root / "secret", base / ".." / "secret",
        fs::path("../secret"), fs::path("sub/../../secret")}) {
    const std::string error = ErrorOf([&] { ReadRegularFileBeneath(base, name, 1 << 20); });
    EXPECT_TRUE(error.find("is not under") != std::string::npos ||
                error.find("'..' is not allowed") != std::string::npos)
        << name << ": " << error;
    EXPECT_EQ(error.find("root:"), std::string::npos) << "the file's contents were echoed";
  }
}

TEST_F(Tree, LinksAreNotFollowedAnywhereBelowTheFolder) {
  fs::create_symlink(root / "secret", base / "link.yaml");
  fs::create_directory_symlink(root, base / "dirlink");
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "link.yaml", 1024);
            }).find("link.yaml: is a symbolic link, which is not followed here"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "dirlink/secret", 1024);
            }).find("is a symbolic link"),
            std::string::npos);
}

TEST_F(Tree, DevicesFifosAndDirectoriesAreRefusedAtOnceByWhatTheyAre) {
  const fs::path fifo = base / "fifo.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "fifo.yaml", 1024);
            }).find("fifo.yaml: is a FIFO, not a file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadRegularFile(fifo, 1024); }).find("is a FIFO"), std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFile("/dev/urandom", 1024);
            }).find("/dev/urandom: is a character device, not a file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadRegularFile("/dev/zero", 1024); }).find("character device"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "sub", 1024);
            }).find("sub: is a directory, not a file"),
            std::string::npos);
  // (Opening the FIFO for reading would wait for a writer, reading the device would run on:
  // either would hang this test until ctest's timeout.)
}

TEST_F(Tree, ALargerFileIsRefusedByItsSizeBeforeItIsRead) {
  {
    std::ofstream big(base / "big.yaml");
    big << std::string(4096, 'x');
  }
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "big.yaml", 4095);
            }).find("big.yaml: is 4096 bytes, more than the 4095 bytes this file may have"),
            std::string::npos);
  EXPECT_EQ(ReadRegularFileBeneath(base, "big.yaml", 4096).size(), 4096u);
}

TEST_F(Tree, AMissingFileOrFolderIsNamed) {
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(base, "none.yaml", 1024);
            }).find("none.yaml: cannot open the file for reading"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              ReadRegularFileBeneath(root / "missing", "a.yaml", 1024);
            }).find("cannot open the folder"),
            std::string::npos);
}

// ParseYamlFile reads through ReadRegularFile: a directory, a FIFO or a device given as a
// config is said to be what it is (it was "the document is empty" or a wait without end).
TEST_F(Tree, AYamlFileThatIsNoFileIsAConfigErrorSayingWhatItIs) {
  const fs::path fifo = base / "config.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(ErrorOf([&] { config::ParseYamlFile(base); }).find("is a directory, not a file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { config::ParseYamlFile(fifo); }).find("is a FIFO, not a file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { config::ParseYamlFile("/dev/urandom"); }).find("character device"),
            std::string::npos);
}

}  // namespace
}  // namespace cubreach::files
