// `cubreach camera calibrate` end to end on the simulator: the calibration-board scenario's
// eyes are recorded by `cubreach sim --record`, calibrated from the folder, and the file
// written must give back the renderer's intrinsics and the eyes' geometry. The truth comes from
// the simulator's own records (the scenario's intrinsics, each frame's X_world_camera from the
// head kinematics), not from the calibration code.

#include <cmath>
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

}  // namespace
}  // namespace cubreach
