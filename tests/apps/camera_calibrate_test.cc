// `cubreach camera calibrate` and `cubreach calibrate eye-head` end to end on the simulator:
// the calibration scenarios' eyes are recorded by `cubreach sim --record`, calibrated from the
// folder, and what comes out must give back the renderer's intrinsics and the eyes' geometry. The
// truth comes from the simulator's own records (the scenario's intrinsics, each frame's
// X_world_camera from the head kinematics), not from the calibration code.

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "drivers/cv_camera/calibration_file.h"
#include "sim/scenario.h"
#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach {
namespace {

namespace fs = std::filesystem;

const std::string kScenario =
    std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/calibration-board.yaml";

struct CliRun {
  int code{-1};
  std::string out, err;
};

CliRun Cubreach(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> argv{CUBREACH_EXE};
  argv.insert(argv.end(), args.begin(), args.end());
  CliRun r;
  r.code = test_support::Run(argv, log, &r.out, &r.err);
  return r;
}

Eigen::Isometry3d Pose(const nlohmann::json& rows) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) X.matrix()(i, j) = rows.at(i).at(j).get<double>();
  }
  return X;
}

// The recording of the scenario, made once for the tests of this file.
class CameraCalibrate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test_support::FreshTempDir("camera-calibrate", "board"));
    const CliRun sim = Cubreach(
        {"sim", "--scenario", kScenario, "--duration", "5.4", "--record", (*dir_ / "rec").string()},
        *dir_ / "sim");
    ASSERT_EQ(sim.code, 0) << sim.out << sim.err;
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path* dir_;
};
fs::path* CameraCalibrate::dir_ = nullptr;

TEST_F(CameraCalibrate, RecoversTheRenderersIntrinsicsAndTheEyesBaseline) {
  const fs::path file = *dir_ / "stereo.yml";
  const CliRun cal = Cubreach({"camera", "calibrate", "--dir", (*dir_ / "rec").string(), "--board",
                               "9x6", "--square", "0.02", "--out", file.string()},
                              *dir_ / "calibrate");
  ASSERT_EQ(cal.code, 0) << cal.out << cal.err;
  EXPECT_NE(cal.out.find("18 views kept"), std::string::npos) << cal.out;  // one per pose
  EXPECT_NE(cal.out.find("12/12 cells"), std::string::npos) << cal.out;

  // The truth: the scenario's intrinsics, and the eyes where the head kinematics put them.
  const sim::Scenario scenario = sim::LoadScenario(kScenario);
  const hal::CameraIntrinsics truth = sim::EyeIntrinsics(scenario.cameras);
  std::ifstream lines(*dir_ / "rec" / "truth.jsonl");
  std::string first;
  ASSERT_TRUE(std::getline(lines, first));
  const nlohmann::json frame = nlohmann::json::parse(first);
  const Eigen::Isometry3d X_WorldLeft = Pose(frame.at("X_world_camera").at("left"));
  const Eigen::Isometry3d X_WorldRight = Pose(frame.at("X_world_camera").at("right"));
  const Eigen::Isometry3d X_RightLeft_truth = X_WorldRight.inverse() * X_WorldLeft;

  for (const hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    SCOPED_TRACE(eye == hal::Eye::kLeft ? "left eye" : "right eye");
    const hal::CameraIntrinsics k = cv_camera::LoadCameraIntrinsics(file, eye);
    EXPECT_EQ(k.width, truth.width);
    EXPECT_EQ(k.height, truth.height);
    EXPECT_NEAR(k.fx / truth.fx, 1.0, 0.005) << k.fx << " vs " << truth.fx;
    EXPECT_NEAR(k.fy / truth.fy, 1.0, 0.005) << k.fy << " vs " << truth.fy;
    EXPECT_NEAR(k.cx, truth.cx, 2.0);
    EXPECT_NEAR(k.cy, truth.cy, 2.0);
    // The renderer has no lens distortion: what the fit finds must be small.
    EXPECT_LT(std::abs(k.distortion[0]) + std::abs(k.distortion[1]), 0.05);
  }
  const Eigen::Isometry3d X_RightLeft = cv_camera::LoadStereoExtrinsics(file);
  const double baseline = X_RightLeft.translation().norm();
  const double baseline_truth = X_RightLeft_truth.translation().norm();
  EXPECT_NEAR(baseline, baseline_truth, 0.001) << baseline << " m vs " << baseline_truth << " m";
  const double direction_deg = std::acos(X_RightLeft.translation().normalized().dot(
                                   X_RightLeft_truth.translation().normalized())) *
                               180.0 / std::numbers::pi;
  EXPECT_LT(direction_deg, 1.0);
  const double rotation_error_deg =
      Eigen::AngleAxisd(X_RightLeft.linear() * X_RightLeft_truth.linear().transpose()).angle() *
      180.0 / std::numbers::pi;
  EXPECT_LT(rotation_error_deg, 0.5)
      << "the eyes converge "
      << Eigen::AngleAxisd(X_RightLeft_truth.linear()).angle() * 180.0 / std::numbers::pi << " deg";
}

TEST_F(CameraCalibrate, TheSquaresSizeSetsTheBaselinesUnits) {
  // The same images with squares said to be twice as large: the same intrinsics, twice the
  // baseline. The pattern's size is the only scale a calibration has.
  const fs::path small = *dir_ / "small.yml", large = *dir_ / "large.yml";
  for (const auto& [square, file] : {std::pair{"0.02", small}, std::pair{"0.04", large}}) {
    const CliRun cal = Cubreach({"camera", "calibrate", "--dir", (*dir_ / "rec").string(),
                                 "--square", square, "--out", file.string()},
                                *dir_ / (std::string("calibrate-") + square));
    ASSERT_EQ(cal.code, 0) << cal.out << cal.err;
  }
  EXPECT_NEAR(cv_camera::LoadStereoExtrinsics(large).translation().norm(),
              2.0 * cv_camera::LoadStereoExtrinsics(small).translation().norm(), 1e-4);
  EXPECT_NEAR(cv_camera::LoadCameraIntrinsics(large).fx, cv_camera::LoadCameraIntrinsics(small).fx,
              0.01);
}

TEST_F(CameraCalibrate, TooFewViewsOrAWrongBoardFailSayingWhy) {
  // Three poses' pairs: the board is seen, but three views cannot calibrate.
  const fs::path few = *dir_ / "few";
  fs::create_directories(few);
  for (const char* pair : {"000002", "000005", "000008"}) {
    for (const char* eye : {"_left.png", "_right.png"}) {
      fs::copy_file(*dir_ / "rec" / "frames" / (std::string(pair) + eye),
                    few / (std::string(pair) + eye));
    }
  }
  const fs::path out = *dir_ / "never.yml";
  CliRun r = Cubreach({"camera", "calibrate", "--dir", few.string(), "--out", out.string()},
                      *dir_ / "few");
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("3 views of the board in both eyes; calibrating needs at least 4"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out));

  // A board of another pattern is never found: nothing is kept.
  r = Cubreach(
      {"camera", "calibrate", "--dir", few.string(), "--board", "7x5", "--out", out.string()},
      *dir_ / "other-board");
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("0 views kept, 0 with the board in one eye only, 3 in neither"),
            std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(out));

  r = Cubreach(
      {"camera", "calibrate", "--dir", few.string(), "--board", "9by6", "--out", out.string()},
      *dir_ / "bad-board");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("--board '9by6': expected COLUMNSxROWS"), std::string::npos) << r.err;
}

// `cubreach calibrate eye-head` on the eye-head scenario's recording (the board held still,
// the head at 16 postures): the cameras' mounting in the eyes as the simulator has it (the
// kinematics' HN), no encoder offset; then the same images with encoders that read the eyes
// wrong by known offsets, which it must find.
struct EyeHeadReport {
  std::array<double, 2> turned_deg{-1, -1}, moved_mm{-1, -1};
  std::array<double, 3> offsets_deg{99, 99, 99};
  double rms_as_read{-1}, rms_with{-1};
};

EyeHeadReport ParseEyeHead(const std::string& out) {
  EyeHeadReport r;
  for (std::size_t e = 0; e < 2; ++e) {
    const std::string key = std::string(e == 0 ? "left" : "right") + " eye: hand-eye";
    const std::size_t at = out.find(key);
    if (at == std::string::npos) continue;
    const std::size_t refined = out.find("refined: turned ", at);
    std::sscanf(out.c_str() + refined, "refined: turned %lf deg, moved %lf mm", &r.turned_deg[e],
                &r.moved_mm[e]);
  }
  const std::size_t at = out.find("tilt ");
  if (at != std::string::npos) {
    std::sscanf(out.c_str() + at, "tilt %lf deg, version %lf deg, vergence %lf deg",
                &r.offsets_deg[0], &r.offsets_deg[1], &r.offsets_deg[2]);
  }
  const std::size_t rms = out.find("postures: ");
  if (rms != std::string::npos) {
    std::sscanf(out.c_str() + rms, "postures: %lf px as read, %lf px", &r.rms_as_read, &r.rms_with);
  }
  return r;
}

// The simulator's cameras sit where the kinematics put them (HN) and its encoders have no
// offset: eye-head must find so, within 0.2 deg and 1.5 mm, 0.05 deg, 0.3 px.
void ExpectTheSimulatorsGeometry(const EyeHeadReport& r, const std::string& out) {
  for (std::size_t e = 0; e < 2; ++e) {
    EXPECT_GE(r.turned_deg[e], 0.0) << out;
    EXPECT_LT(r.turned_deg[e], 0.2) << out;
    EXPECT_GE(r.moved_mm[e], 0.0) << out;
    EXPECT_LT(r.moved_mm[e], 1.5) << out;
  }
  for (double offset : r.offsets_deg) EXPECT_LT(std::abs(offset), 0.05) << out;
  EXPECT_LT(r.rms_as_read, 0.3) << out;
}

TEST(CalibrateEyeHead, FindsTheCamerasInTheEyesAndTheEyesEncoderOffsets) {
  const fs::path dir = test_support::FreshTempDir("eye-head", "board");
  const std::string scenario =
      std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/eye-head-calibration.yaml";
  const CliRun sim = Cubreach(
      {"sim", "--scenario", scenario, "--duration", "16", "--record", (dir / "rec").string()},
      dir / "sim");
  ASSERT_EQ(sim.code, 0) << sim.out << sim.err;

  CliRun cal =
      Cubreach({"calibrate", "eye-head", "--dir", (dir / "rec").string(), "--square", "0.02"},
               dir / "as-recorded");
  ASSERT_EQ(cal.code, 0) << cal.out << cal.err;
  EXPECT_NE(cal.out.find("16 with the head at rest, 16 of them with the board in both eyes"),
            std::string::npos)
      << cal.out;
  EyeHeadReport r = ParseEyeHead(cal.out);
  ExpectTheSimulatorsGeometry(r, cal.out);

  // Encoders that read tilt 1.0 deg, version -0.7 deg and vergence 0.5 deg short.
  const std::array<double, 3> offsets_deg{1.0, -0.7, 0.5};
  const fs::path wrong = dir / "wrong-zeros";
  fs::create_directories(wrong);
  fs::create_directory_symlink(dir / "rec" / "frames", wrong / "frames");
  {
    std::ifstream in(dir / "rec" / "truth.jsonl");
    std::ofstream out(wrong / "joints.jsonl");
    for (std::string line; std::getline(in, line);) {
      const nlohmann::json truth = nlohmann::json::parse(line);
      std::vector<double> head = truth.at("joints").at("head").get<std::vector<double>>();
      for (std::size_t i = 0; i < 3; ++i) head[3 + i] -= offsets_deg[i] * std::numbers::pi / 180.0;
      out << nlohmann::json{{"sequence", truth.at("sequence")},
                            {"joints", {{"head", head}, {"torso", truth.at("joints").at("torso")}}}}
                 .dump()
          << "\n";
    }
  }
  cal = Cubreach({"calibrate", "eye-head", "--dir", wrong.string(), "--square", "0.02"},
                 dir / "wrong-zeros");
  ASSERT_EQ(cal.code, 0) << cal.out << cal.err;
  r = ParseEyeHead(cal.out);
  for (std::size_t i = 0; i < 3; ++i)
    EXPECT_NEAR(r.offsets_deg[i], offsets_deg[i], 0.05) << cal.out;
  EXPECT_GT(r.rms_as_read, 3.0 * r.rms_with) << cal.out;  // the offsets explain the images
}

// The same, recorded as on the robot: `calibrate record-head` on config/icub-sim.yaml (the
// `sim` backend) with the eye-head scenario (the board held still): the head held and moved
// through 12 postures, each pair saved with the encoders it read; eye-head then finds the
// simulator's geometry from that folder as from the simulator's own recording.
TEST(CalibrateEyeHead, RecordHeadRecordsWhatEyeHeadNeedsOnTheRobotADaemonConfigNames) {
  const fs::path dir = test_support::FreshTempDir("eye-head", "record-head");
  std::string text = test_support::ReadText(fs::path(CUBREACH_SOURCE_DIR) / "config/icub-sim.yaml");
  const std::string from = "scenario: config/scenarios/ball-fixed-on-table.yaml";
  ASSERT_NE(text.find(from), std::string::npos) << "config/icub-sim.yaml has no '" << from << "'";
  text.replace(text.find(from), from.size(),
               "scenario: " + std::string(CUBREACH_SOURCE_DIR) +
                   "/config/scenarios/eye-head-calibration.yaml");
  const fs::path config = dir / "icub-sim.yaml";
  std::ofstream(config) << text;

  const CliRun rec = Cubreach(
      {"calibrate", "record-head", "--config", config.string(), "--dir", (dir / "rec").string(),
       "--postures", "12", "--span-deg", "6", "--settle-s", "0.5", "--square", "0.02"},
      dir / "record");
  ASSERT_EQ(rec.code, 0) << rec.out << rec.err;
  EXPECT_NE(rec.out.find("posture 12/12: head ["), std::string::npos) << rec.out;
  // How many postures had the board in both eyes: most (one at the span's edge here had not),
  // and eye-head must find it in as many.
  int with_board = -1;
  const std::size_t counted = rec.out.find("12 postures, ");
  ASSERT_NE(counted, std::string::npos) << rec.out;
  std::sscanf(rec.out.c_str() + counted, "12 postures, %d with the board", &with_board);
  EXPECT_GE(with_board, 10) << rec.out;
  int lines = 0;
  {
    std::ifstream in(dir / "rec" / "joints.jsonl");
    for (std::string line; std::getline(in, line);) lines += !line.empty();
  }
  EXPECT_EQ(lines, 24);
  EXPECT_TRUE(fs::exists(dir / "rec" / "000023_right.png"));

  const CliRun cal = Cubreach(
      {"calibrate", "eye-head", "--dir", (dir / "rec").string(), "--square", "0.02"}, dir / "cal");
  ASSERT_EQ(cal.code, 0) << cal.out << cal.err;
  EXPECT_NE(cal.out.find("24 pairs, 12 with the head at rest, " + std::to_string(with_board) +
                         " of them with the board in both eyes"),
            std::string::npos)
      << cal.out;
  const EyeHeadReport r = ParseEyeHead(cal.out);
  ExpectTheSimulatorsGeometry(r, cal.out);
}

TEST(CalibrateEyeHead, AFolderWithoutEncodersIsRefusedSayingWhy) {
  const fs::path dir = test_support::FreshTempDir("eye-head", "no-joints");
  const CliRun cal = Cubreach({"calibrate", "eye-head", "--dir", dir.string()}, dir / "cal");
  EXPECT_EQ(cal.code, 2) << cal.out << cal.err;
  EXPECT_NE(cal.err.find("no joints.jsonl or truth.jsonl"), std::string::npos) << cal.err;
}

}  // namespace
}  // namespace cubreach
