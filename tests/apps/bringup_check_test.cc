// `cubreach bringup check` on the in-process simulator (config/icub-sim.yaml, the `sim`
// backend and its own eyes): every step passes, jogs included, and the operator's answers
// count; its colour step fails, naming the file,
// without a colour database; and cameras without their calibration fail. The CAN side (a missing
// board, a wrong encoder sign) is bringup_check_vcan_test.cc's, through real vcan.

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// config/icub-sim.yaml with its colour database at `colors` and, when given, `cameras` (a
// `cameras:` block) instead of the simulator's own eyes.
fs::path SimConfig(const fs::path& dir, const fs::path& colors, const std::string& cameras = "") {
  std::string text =
      test_support::ReadText(fs::path(CUBREACH_SOURCE_DIR) / "config" / "icub-sim.yaml");
  const std::string from = "colors: runs/cubreachd-sim/colors.yaml";
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "config/icub-sim.yaml has no '" << from << "'";
  if (at != std::string::npos) text.replace(at, from.size(), "colors: " + colors.string());
  // Its relative paths are the daemon's working folder's: the repository's here.
  const std::string scenarios = "config/scenarios/";
  const std::size_t s = text.find(scenarios);
  EXPECT_NE(s, std::string::npos);
  if (s != std::string::npos) {
    text.replace(s, scenarios.size(), std::string(CUBREACH_SOURCE_DIR) + "/" + scenarios);
  }
  if (!cameras.empty()) {
    const std::string own = "cameras:\n  backend: robot\n";
    const std::size_t c = text.find(own);
    EXPECT_NE(c, std::string::npos) << "config/icub-sim.yaml has no '" << own << "'";
    if (c != std::string::npos) text.replace(c, own.size(), cameras);
  }
  const fs::path file = dir / "icub-sim.yaml";
  std::ofstream(file) << text;
  return file;
}

// The colour database in `dir` (colors.yaml), as the bring-up script makes it.
void LearnColours(const fs::path& dir) {
  std::string out, err;
  ASSERT_EQ(test_support::Run({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                              dir / "colours", &out, &err, {}, 180s),
            0)
      << out << err;
}

int Check(const fs::path& config, const fs::path& log, std::string* out, std::string* err,
          const std::vector<std::string>& more = {}) {
  std::vector<std::string> argv{CUBREACH_EXE, "bringup", "check", "--config", config.string()};
  argv.insert(argv.end(), more.begin(), more.end());
  return test_support::Run(argv, log, out, err, {}, 120s);
}

// The PASS line of the jog of `joint`, or "" (a failure) when there is none.
std::string JogLine(const std::string& out, const std::string& joint) {
  const std::size_t at = out.find("PASS  jog       " + joint + " ");
  EXPECT_NE(at, std::string::npos) << joint << "\n" << out;
  return at == std::string::npos ? "" : out.substr(at, out.find('\n', at) - at);
}

TEST(BringupCheckSim, EveryStepPassesOnTheSimulator) {
  const fs::path dir = test_support::FreshTempDir("bringup-sim", "good");
  std::string out, err;
  LearnColours(dir);
  if (HasFatalFailure()) return;
  const fs::path config = SimConfig(dir, dir / "colors.yaml");
  const int code = Check(config, dir / "check", &out, &err, {"--jog", "r_elbow,eyes_tilt"});
  EXPECT_EQ(code, 0) << out << err;
  for (const char* step : {"config", "boards", "encoders", "limits", "hold", "cameras"}) {
    EXPECT_NE(out.find(std::string("PASS  ") + step), std::string::npos) << step << "\n" << out;
  }
  // Each joint out and back at 2 deg/s; the encoder follows; the hand and the eyes as the
  // kinematics say, and the markers' images with them.
  const std::string elbow = JogLine(out, "r_elbow");
  EXPECT_NE(elbow.find("r_elbow +5.0 deg at 2.0 deg/s: read +5.0"), std::string::npos) << elbow;
  EXPECT_NE(elbow.find("expected: the right hand "), std::string::npos) << elbow;
  EXPECT_NE(elbow.find("the eyes agree ("), std::string::npos) << elbow;
  const std::string tilt = JogLine(out, "eyes_tilt");
  EXPECT_NE(tilt.find("the left eye turns "), std::string::npos) << tilt;
  EXPECT_NE(tilt.find(" deg up"), std::string::npos) << tilt;
  EXPECT_NE(tilt.find("the eyes agree ("), std::string::npos) << tilt;
  EXPECT_NE(out.find("PASS  boards    sim opened: right_arm (7 joints), head (6 joints), torso"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("PASS  colours   the ball in both eyes"), std::string::npos) << out;
  EXPECT_NE(out.find("bring-up check passed"), std::string::npos) << out;
}

// With --ask the operator answers each jog on stdin: yes passes, anything else fails, naming
// the answer and what was expected; an arm jog the workspace guard refuses (the arm already too
// close to the table), and a locked or unknown joint, fail before anything moves.
TEST(BringupCheckSim, TheOperatorsAnswerToEachJogCounts) {
  const fs::path dir = test_support::FreshTempDir("bringup-sim", "ask");
  std::string out, err;
  LearnColours(dir);
  if (HasFatalFailure()) return;
  const fs::path config = SimConfig(dir, dir / "colors.yaml");
  const int code = test_support::Run(
      {"/bin/sh", "-c",
       "printf 'y\\nno\\n' | \"$0\" bringup check --config \"$1\" --hold-s 0.2 --jog-deg 2 --ask "
       "--jog r_wrist_pitch,neck_pitch",
       CUBREACH_EXE, config.string()},
      dir / "ask", &out, &err, {}, 120s);
  EXPECT_EQ(code, 1) << out << err;
  EXPECT_NE(JogLine(out, "r_wrist_pitch").find("; the operator confirmed"), std::string::npos);
  EXPECT_NE(out.find("FAIL  jog       neck_pitch +2.0 deg at 2.0 deg/s: the operator answered "
                     "'no' to: the left eye turns "),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("neck_pitch +2.0 deg: the left eye turns"), std::string::npos)
      << "no question asked:\n"
      << out;
  // The workspace guard's table clearance made 0.4 m: the arm is already too close to the
  // table, and the step fails before it moves.
  const fs::path guarded = dir / "guarded.yaml";
  {
    std::string text = test_support::ReadText(config);
    const std::string from = "table_clearance_m: 0.01";
    ASSERT_NE(text.find(from), std::string::npos);
    text.replace(text.find(from), from.size(), "table_clearance_m: 0.4");
    std::ofstream(guarded) << text;
  }
  EXPECT_EQ(Check(guarded, dir / "guarded", &out, &err, {"--jog", "r_elbow"}), 1) << out << err;
  EXPECT_NE(out.find("FAIL  jog       r_elbow at "), std::string::npos) << out;
  EXPECT_NE(out.find(" deg: the arm is already too close (the "), std::string::npos) << out;
  EXPECT_NE(out.find(" mm from the table (clearance 400 mm)); move it clear before jogging"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find("PASS  jog"), std::string::npos) << out;
  EXPECT_EQ(Check(config, dir / "locked", &out, &err, {"--jog", "torso_yaw"}), 1) << out << err;
  EXPECT_NE(out.find("FAIL  jog       no held joint 'torso_yaw' (the held joints: "
                     "r_shoulder_pitch, "),
            std::string::npos)
      << out;
}

TEST(BringupCheckSim, AMissingColourDatabaseFailsTheColourStepNamingIt) {
  const fs::path dir = test_support::FreshTempDir("bringup-sim", "no-colours");
  std::string out, err;
  const int code = Check(SimConfig(dir, dir / "none.yaml"), dir / "check", &out, &err);
  EXPECT_EQ(code, 1) << out << err;
  EXPECT_NE(out.find("PASS  hold"), std::string::npos) << out;
  EXPECT_NE(out.find("FAIL  colours   " + (dir / "none.yaml").string()), std::string::npos) << out;
  EXPECT_NE(err.find("bring-up check failed at 'colours'"), std::string::npos) << err;
}

// Real cameras are the `files` backend here (pairs the simulator recorded): without their
// calibration files the check fails at `cameras`, saying so; with the file `camera calibrate`
// made from the simulator's chessboard it passes, and finds the ball in them.
TEST(BringupCheckSim, CamerasWithoutTheirCalibrationFailAndWithItPass) {
  const fs::path dir = test_support::FreshTempDir("bringup-sim", "cameras");
  const std::string scenarios = std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/";
  std::string out, err;
  LearnColours(dir);
  if (HasFatalFailure()) return;
  ASSERT_EQ(test_support::Run({CUBREACH_EXE, "sim", "--scenario", scenarios + "default.yaml",
                               "--duration", "0.1", "--record", (dir / "pairs").string()},
                              dir / "pairs", &out, &err, {}, 120s),
            0)
      << out << err;
  ASSERT_EQ(
      test_support::Run({CUBREACH_EXE, "sim", "--scenario", scenarios + "calibration-board.yaml",
                         "--duration", "5.4", "--record", (dir / "board").string()},
                        dir / "board", &out, &err, {}, 120s),
      0)
      << out << err;
  ASSERT_EQ(
      test_support::Run({CUBREACH_EXE, "camera", "calibrate", "--dir", (dir / "board").string(),
                         "--square", "0.02", "--out", (dir / "stereo.yml").string()},
                        dir / "calibrate", &out, &err, {}, 120s),
      0)
      << out << err;
  const std::string files =
      "cameras:\n  backend: files\n  options:\n    dir: " + (dir / "pairs").string() + "\n";
  int code = Check(SimConfig(dir, dir / "colors.yaml", files), dir / "uncalibrated", &out, &err);
  EXPECT_EQ(code, 1) << out << err;
  EXPECT_NE(out.find("PASS  hold"), std::string::npos) << out;
  EXPECT_NE(out.find("FAIL  cameras"), std::string::npos) << out;
  EXPECT_NE(out.find("but not calibrated: cameras.options.left_calibration and right_calibration"),
            std::string::npos)
      << out;
  const std::string calibrated = files + "    left_calibration: " + (dir / "stereo.yml").string() +
                                 "\n    right_calibration: " + (dir / "stereo.yml").string() + "\n";
  code = Check(SimConfig(dir, dir / "colors.yaml", calibrated), dir / "calibrated", &out, &err);
  EXPECT_EQ(code, 0) << out << err;
  EXPECT_NE(out.find("PASS  cameras   pair 1 from files: 320x240"), std::string::npos) << out;
  EXPECT_NE(out.find(", calibrated by " + (dir / "stereo.yml").string()), std::string::npos) << out;
  EXPECT_NE(out.find("PASS  colours   the ball in both eyes"), std::string::npos) << out;
}

}  // namespace
}  // namespace cubreach
