// `cubreach sim` end to end: the binary runs a scenario, records and snapshots it, and refuses
// a bad scenario with a located message.

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/build_paths.h"

namespace {

namespace fs = std::filesystem;

struct Result {
  int status{-1};
  std::string output;
};

Result RunCli(const std::string& args) {
  const std::string command = std::string(CUBREACH_EXE) + " " + args + " 2>&1";
  Result r;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) r.output.append(buffer, n);
  const int status = ::pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

fs::path Temp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

const std::string kDefault = std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/default.yaml";

TEST(SimCli, RunsRecordsAndSnapshotsAScenario) {
  const fs::path dir = Temp("cubreach-sim-cli");
  const fs::path png = Temp("cubreach-sim-snap") += ".png";
  const Result r = RunCli("sim --scenario " + kDefault + " --duration 0.2 --record " + dir.string() +
                       " --snapshot " + png.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("0.200 s simulated"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("recorded 7 stereo pairs"), std::string::npos) << r.output;  // 0 … 0.2 s
  EXPECT_TRUE(fs::exists(dir / "meta.json"));
  EXPECT_TRUE(fs::exists(dir / "frames/000001_left.png"));
  EXPECT_TRUE(fs::exists(dir / "frames/000007_right.png"));
  std::ifstream truth(dir / "truth.jsonl");
  int lines = 0;
  for (std::string line; std::getline(truth, line);) ++lines;
  EXPECT_EQ(lines, 7);
  const cv::Mat snapshot = cv::imread(png.string());
  EXPECT_EQ(snapshot.cols, 640);
  EXPECT_EQ(snapshot.rows, 721);
  // A second run into the same folder would overwrite the recording: refused.
  const Result again = RunCli("sim --scenario " + kDefault + " --duration 0.05 --record " + dir.string());
  EXPECT_NE(again.status, 0);
  EXPECT_NE(again.output.find("already holds a recording"), std::string::npos) << again.output;
  fs::remove_all(dir);
  fs::remove(png);
}

TEST(SimCli, PacedRunKeepsToTheWallClock) {
  // At --rate 2 the world runs 0.6 simulated seconds in 0.3 s of wall clock: never sooner (a
  // paced world is never ahead of its clock, whatever the load) and, on a machine that gives
  // it the CPU (ctest runs this test at SCHED_RR where permitted), not much later. Three runs,
  // each checked for the first; the quickest for the second (it reads the simulator's time
  // after 5 ms sleeps, so 1.95× at best).
  double quickest_rate = 0;
  for (int run = 0; run < 3; ++run) {
    const Result r = RunCli("sim --scenario " + kDefault + " --duration 0.6 --realtime --rate 2");
    ASSERT_EQ(r.status, 0) << r.output;
    ASSERT_NE(r.output.find("paced"), std::string::npos) << r.output;
    const std::size_t at = r.output.find(" s simulated in ");
    ASSERT_NE(at, std::string::npos) << r.output;
    const double simulated_s = std::stod(r.output.substr(r.output.rfind(' ', at - 1) + 1));
    const double wall_s = std::stod(r.output.substr(at + 16));
    EXPECT_GE(simulated_s, 0.6) << r.output;
    EXPECT_GE(wall_s, 0.3 - 0.002) << "ran ahead of the wall clock: " << r.output;
    quickest_rate = std::max(quickest_rate, simulated_s / wall_s);
  }
  EXPECT_GT(quickest_rate, 1.8) << "the paced world kept below 90 % of --rate 2";
}

TEST(SimCli, ABadScenarioIsRefusedWithItsLocation) {
  const fs::path file = Temp("cubreach-bad-scenario") += ".yaml";
  {
    std::ofstream out(file);
    out << "name: bad\nball:\n  position: [0.3, 0.0, 0.56]\n";
  }
  const Result r = RunCli("sim --scenario " + file.string() + " --duration 0.1");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file.string() + ":3:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ball.position"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("inside the table"), std::string::npos) << r.output;
  fs::remove(file);
}

}  // namespace
