// `cubreach anfis import`, run as a user runs it: what it prints about a file it accepts.

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "tests/support/build_paths.h"

namespace cubreach::anfis {
namespace {

namespace fs = std::filesystem;

// Issue 16: older toolbox files pad MF parameters with zeros; import reads them and says so.
TEST(AnfisCli, ImportOfZeroPaddedParametersWarnsAndWrites) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("cubreach-anfis-cli-{}", ::getpid());
  fs::create_directories(dir);
  std::ofstream(dir / "old.fis")
      << "[System]\nName='t'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\nNumRules=1\n\n"
         "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=1\nMF1='a1':'gbellmf',[0.5 2 0.2 0]\n\n"
         "[Output1]\nName='y'\nRange=[0 1]\nNumMFs=1\nMF1='c':'constant',[0.25]\n\n"
         "[Rules]\n1, 1 (1) : 1\n";
  const std::string command =
      fmt::format("cd '{}' && '{}' anfis import --fis old.fis --out m.json > out.txt 2> err.txt",
                  dir.string(), CUBREACH_EXE);
  const int status = std::system(command.c_str());
  std::ifstream err_file(dir / "err.txt");
  std::stringstream err;
  err << err_file.rdbuf();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << err.str();
  EXPECT_NE(err.str().find("cubreach: warning: old.fis:12:5: gbellmf takes 3 parameters, found "
                           "4; the surplus zeros are ignored"),
            std::string::npos)
      << err.str();
  EXPECT_TRUE(fs::exists(dir / "m.json"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cubreach::anfis
