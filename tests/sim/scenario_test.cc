#include "sim/scenario.h"

#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "kinematics/camera.h"
#include "sim/world.h"
#include "tests/support/build_paths.h"

namespace cubreach::sim {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> ShippedScenarios() {
  std::vector<fs::path> files;
  for (const auto& entry :
       fs::directory_iterator(fs::path(CUBREACH_SOURCE_DIR) / "config/scenarios")) {
    if (entry.path().extension() == ".yaml") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

/// Loads text expected to fail; returns the error.
config::ConfigError LoadError(const std::string& text) {
  try {
    LoadScenarioString(text, "bad.yaml");
  } catch (const config::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return config::ConfigError("", 0, 0, "", "");
}

// Where a point of the calibration board (board frame) appears in an eye, if in front of it.
std::optional<Eigen::Vector2d> BoardPointInEye(const World& world, const Eigen::Vector3d& p_Board,
                                               int eye) {
  ScenePose pose;
  world.CapturePose(&pose);
  const Eigen::Vector3d p_Camera = pose.X_WorldCamera[static_cast<std::size_t>(eye)].inverse() *
                                   world.X_WorldCalibrationBoard() * p_Board;
  Eigen::Vector2d uv;
  if (!kinematics::Project(world.scene().eye_intrinsics, p_Camera, &uv)) return std::nullopt;
  return uv;
}

// A ball scenario has its ball in view of both eyes; the calibration scenario (no ball) its
// board's centre.
TEST(Scenario, ShippedScenariosLoadWithTheBallOrTheBoardInViewOfBothEyes) {
  const std::vector<fs::path> files = ShippedScenarios();
  ASSERT_GE(files.size(), 7u);
  bool has_default = false;
  for (const fs::path& file : files) {
    SCOPED_TRACE(file.string());
    const Scenario s = LoadScenario(file);
    EXPECT_EQ(s.source, file.string());
    has_default = has_default || file.filename() == "default.yaml";
    World world(s);
    GroundTruth truth = world.MakeGroundTruth();
    world.ComputeGroundTruth(&truth);
    EXPECT_EQ(truth.markers.size(), 5u);
    if (!s.ball.enabled) {
      ASSERT_TRUE(s.calibration_board.enabled) << "neither a ball nor a calibration board";
      for (int eye = 0; eye < 2; ++eye) {
        const std::optional<Eigen::Vector2d> uv =
            BoardPointInEye(world, Eigen::Vector3d::Zero(), eye);
        ASSERT_TRUE(uv.has_value()) << "eye " << eye;
        EXPECT_GT(uv->x(), 0.0);
        EXPECT_LT(uv->x(), s.cameras.width);
        EXPECT_GT(uv->y(), 0.0);
        EXPECT_LT(uv->y(), s.cameras.height);
      }
      continue;
    }
    ASSERT_TRUE(truth.ball.present);
    EXPECT_TRUE(truth.ball.visible(hal::Eye::kLeft));
    EXPECT_TRUE(truth.ball.visible(hal::Eye::kRight));
  }
  EXPECT_TRUE(has_default);
}

TEST(Scenario, TheDefaultBallIsWithinReachOfThePalm) {
  const Scenario s = LoadScenario(fs::path(CUBREACH_SOURCE_DIR) / "config/scenarios/default.yaml");
  const kinematics::IcubKinematics kin = ScenarioKinematics(s.robot);
  // Damped least squares on the 7 arm joints from the scenario's pose, with joint limits.
  const kinematics::DhChain& arm = kin.arm(kinematics::Side::kRight);
  std::vector<double> q(10, 0.0);
  for (int i = 0; i < 7; ++i)
    q[static_cast<std::size_t>(3 + i)] =
        s.robot.right_arm_deg[static_cast<std::size_t>(i)] * M_PI / 180.0;
  const Eigen::Vector3d target =
      kin.X_RootWorld() *
      Eigen::Vector3d(s.ball.position[0], s.ball.position[1], s.ball.position[2]);
  for (int it = 0; it < 500; ++it) {
    const Eigen::Vector3d e = target - arm.EndPose(q).translation();
    kinematics::PositionJacobian J;
    ASSERT_TRUE(arm.PointJacobian(q, Eigen::Vector3d::Zero(), arm.num_links(), &J));
    const Eigen::MatrixXd Ja = J.rightCols(7);
    const Eigen::VectorXd dq =
        Ja.transpose() * (Ja * Ja.transpose() + 1e-4 * Eigen::Matrix3d::Identity()).inverse() * e;
    for (int i = 0; i < 7; ++i) q[static_cast<std::size_t>(3 + i)] += 0.5 * dq(i);
    arm.ClampToLimits(q);
  }
  EXPECT_LT((target - arm.EndPose(q).translation()).norm(), 1e-3);
}

TEST(Scenario, BuiltInDefaultsAreTheDocumentedOnes) {
  const Scenario s;
  EXPECT_DOUBLE_EQ(s.physics.step_s, 0.001);
  EXPECT_DOUBLE_EQ(s.ball.radius, 0.04);
  EXPECT_EQ(s.robot.markers.size(), 5u);
  EXPECT_TRUE(s.robot.torso_locked);
  const hal::CameraIntrinsics k = EyeIntrinsics(s.cameras);
  EXPECT_EQ(k.width, 320);
  EXPECT_EQ(k.height, 240);
  EXPECT_NEAR(k.fx, 257.34, 0.005);
  EXPECT_NEAR(k.fy, 257.34, 0.005);
  EXPECT_DOUBLE_EQ(k.cx, 160.0);
  EXPECT_DOUBLE_EQ(k.cy, 120.0);
  EyeCameraConfig big;
  big.width = 640;
  big.height = 480;
  const hal::CameraIntrinsics k2 = EyeIntrinsics(big);
  EXPECT_NEAR(k2.fx, 514.681, 0.005);
  EXPECT_DOUBLE_EQ(k2.cx, 320.0);
  big.fx = 300.0;
  EXPECT_DOUBLE_EQ(EyeIntrinsics(big).fy, 300.0);  // fy follows an explicit fx
  // The default scenario file says what the built-in defaults are.
  const Scenario file =
      LoadScenario(fs::path(CUBREACH_SOURCE_DIR) / "config/scenarios/default.yaml");
  EXPECT_EQ(file.robot.right_arm_deg, s.robot.right_arm_deg);
  EXPECT_EQ(file.robot.head_deg, s.robot.head_deg);
  EXPECT_EQ(file.ball.position, s.ball.position);
  EXPECT_EQ(file.table.top_centre, s.table.top_centre);
  ASSERT_EQ(file.robot.markers.size(), s.robot.markers.size());
  for (std::size_t i = 0; i < s.robot.markers.size(); ++i) {
    EXPECT_EQ(file.robot.markers[i].name, s.robot.markers[i].name);
    EXPECT_EQ(file.robot.markers[i].position, s.robot.markers[i].position);
    EXPECT_EQ(file.robot.markers[i].colour, s.robot.markers[i].colour);
  }
}

TEST(Scenario, ColoursByNameOrComponents) {
  const Scenario s =
      LoadScenarioString("ball: {colour: [0.2, 0.4, 0.6]}\ntable: {colour: grey}\n", "c.yaml");
  EXPECT_EQ(s.ball.colour, (Colour{0.2, 0.4, 0.6}));
  EXPECT_EQ(s.table.colour, (Colour{0.5, 0.5, 0.5}));
  const auto e1 = LoadError("ball: {colour: mauve}\n");
  EXPECT_EQ(e1.key(), "ball.colour");
  EXPECT_EQ(e1.line(), 1);
  EXPECT_NE(e1.message().find("unknown colour 'mauve'"), std::string::npos) << e1.what();
  const auto e2 = LoadError("ball:\n  colour: [0.2, 1.5, 0.1]\n");
  EXPECT_EQ(e2.key(), "ball.colour[1]");
  EXPECT_EQ(e2.line(), 2);
}

TEST(Scenario, BadValuesNameFileLineAndKey) {
  struct Case {
    std::string text, key;
    int line;
    std::string words;
  };
  const std::vector<Case> cases = {
      {"name: x\nball:\n  radius: -0.04\n", "ball.radius", 3, "expected a value in"},
      {"ball:\n  radiuss: 0.04\n", "ball.radiuss", 2, "unknown key"},
      {"physics:\n  step_s: 0.5\n", "physics.step_s", 2, "expected a value in"},
      {"robot:\n  right_arm_deg: [0, 0, 0, 0, 0, 0, 0]\n", "robot.right_arm_deg", 2,
       "r_elbow"},  // the elbow's lower limit is 5.5°
      {"robot:\n  head_deg: [0, 0, 0, 0, 0, 45]\n", "robot.head_deg", 2, "eyes_vergence"},
      {"robot:\n  arm_version: '3.0'\n", "robot.arm_version", 2, "1.x or 2.x"},
      {"robot:\n  markers:\n    - {name: a}\n    - {name: a}\n", "robot.markers", 3, "twice"},
      {"objects:\n  - {name: cup, shape: box, size: [0.1]}\n", "objects[0].size", 2, "3 size"},
      {"cameras:\n  width: 8\n", "cameras.width", 2, "expected a value in"},
      {"lighting:\n  lights: [{direction: [0, 0, 0]}]\n", "lighting.lights[0].direction", 2,
       "non-zero"},
      {"robot:\n  arm_motors: {max_torque_nm: [1, 2]}\n", "robot.arm_motors", 2, "7 values"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const config::ConfigError e = LoadError(c.text);
    EXPECT_EQ(e.file(), "bad.yaml");
    EXPECT_EQ(e.key(), c.key);
    EXPECT_EQ(e.line(), c.line);
    EXPECT_NE(std::string(e.what()).find(c.words), std::string::npos) << e.what();
  }
}

TEST(Scenario, AtMost64Objects) {
  // Small spheres on a grid far from the robot, the table and each other.
  const auto objects = [](int n) {
    std::string text = "objects:\n";
    for (int i = 0; i < n; ++i) {
      text += fmt::format(
          "  - {{name: o{}, shape: sphere, size: [0.01], fixed: true, position: [{}, {}, 0.5]}}\n",
          i, 2.0 + 0.1 * (i % 8), 2.0 + 0.1 * (i / 8));
    }
    return text;
  };
  EXPECT_EQ(LoadScenarioString(objects(64), "many.yaml").objects.size(), 64u);
  const config::ConfigError e = LoadError(objects(65));
  EXPECT_EQ(e.file(), "bad.yaml");
  EXPECT_EQ(e.key(), "objects");
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(std::string(e.what()).find("at most 64 entries (bodies of a table scene), got 65"),
            std::string::npos)
      << e.what();
}

TEST(Scenario, AtMost16MarkersAnd4Lights) {
  const auto markers = [](int n) {
    std::string text = "robot:\n  markers:\n";
    for (int i = 0; i < n; ++i) {
      text += fmt::format("    - {{name: m{}, position: [0, 0, {}]}}\n", i, 0.001 * i);
    }
    return text;
  };
  EXPECT_EQ(LoadScenarioString(markers(16), "markers.yaml").robot.markers.size(), 16u);
  config::ConfigError e = LoadError(markers(17));
  EXPECT_EQ(e.key(), "robot.markers");
  EXPECT_NE(std::string(e.what()).find("at most 16 markers"), std::string::npos) << e.what();

  const auto lights = [](int n) {
    std::string text = "lighting:\n  lights:\n";
    for (int i = 0; i < n; ++i) text += "    - {direction: [0, 0, 1]}\n";
    return text;
  };
  EXPECT_EQ(LoadScenarioString(lights(4), "lights.yaml").lighting.lights.size(), 4u);
  e = LoadError(lights(5));
  EXPECT_EQ(e.key(), "lighting.lights");
  EXPECT_NE(std::string(e.what()).find("at most 4 lights, got 5"), std::string::npos) << e.what();
}

TEST(Scenario, AMissingFileIsAClearError) {
  try {
    LoadScenario("/nonexistent/scenario.yaml");
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scenario.yaml"), std::string::npos);
  }
}

TEST(Scenario, ObjectsInsideTheRobotTheTableOrEachOtherAreRefused) {
  struct Case {
    std::string text, key;
    int line;
    std::string words;
  };
  const std::vector<Case> cases = {
      // Half inside the table top (top at z = 0.55).
      {"ball:\n  position: [0.3, 0.0, 0.56]\n", "ball.position", 2, "inside the table"},
      // Where the default pose puts the right hand.
      {"ball:\n  position: [0.22, -0.2, 0.67]\n", "ball.position", 2, "inside the robot's"},
      // In the chest.
      {"table: {enabled: false}\nball:\n  position: [-0.02, 0.0, 0.75]\n", "ball.position", 3,
       "inside the robot's chest"},
      {"table: {enabled: false}\nball:\n  position: [0.5, 0.0, 0.01]\n", "ball.position", 3,
       "inside the floor"},
      {"objects:\n  - name: cube\n    shape: box\n    size: [0.1, 0.1, 0.1]\n"
       "    position: [0.27, -0.1, 0.61]\n",
       "objects[0].position", 5, "inside the ball"},
      {"objects:\n  - {name: a, shape: sphere, size: [0.05], position: [0.4, 0.2, 0.6]}\n"
       "  - {name: b, shape: sphere, size: [0.05], position: [0.42, 0.2, 0.6]}\n",
       "objects[1].position", 3, "inside object 'a'"},
      // The arm straight ahead at table height: the initial pose itself is refused.
      {"robot:\n  right_arm_deg: [-60, 20, 0, 10, 0, 0, 0]\ntable:\n  top_centre: [0.35, 0, 0.7]\n"
       "ball:\n  position: [0.4, 0.0, 0.74]\n",
       "robot.right_arm_deg", 2, "inside the table"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const config::ConfigError e = LoadError(c.text);
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_EQ(e.line(), c.line) << e.what();
    EXPECT_NE(std::string(e.what()).find(c.words), std::string::npos) << e.what();
  }
  // Resting on the table is fine, and so is a ball in the air (it falls).
  EXPECT_NO_THROW(LoadScenarioString("ball: {position: [0.3, 0.0, 0.59]}\n", "ok.yaml"));
  EXPECT_NO_THROW(LoadScenarioString("ball: {position: [0.3, 0.0, 0.8]}\n", "ok.yaml"));
}

TEST(Scenario, AWorldBuiltFromABadScenarioInCodeIsRefusedToo) {
  Scenario s;
  s.ball.position = {0.3, 0.0, 0.55};
  try {
    World world(s);
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "ball.position");
    EXPECT_NE(std::string(e.what()).find("inside the table"), std::string::npos);
  }
}

}  // namespace
}  // namespace cubreach::sim
