// `reach pose FILE`: the target file's two forms and its errors (apps/cubreachd/reach_target.h).

#include "apps/cubreachd/reach_target.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "tests/support/build_paths.h"
#include "tests/support/error_of.h"
#include "tests/support/temp_dir.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

fs::path Write(const std::string& name, const std::string& text) {
  const fs::path dir = test_support::FreshTempDir("reach-target", "files");
  const fs::path file = dir / name;
  std::ofstream(file) << text;
  return file;
}

using test_support::ErrorOf;

TEST(ReachTarget, FivePointsPerEyeBecomeTheTwentyFeaturesInTheModelsOrder) {
  const fs::path file = Write("points.yaml",
                              "left: [[10, 11], [20, 21], [30, 31], [40, 41], [50, 51]]\n"
                              "right: [[110, 111], [120, 121], [130, 131], [140, 141], "
                              "[150, 151.5]]\n");
  const PoseTargetFile target = LoadPoseTargetFile(file);
  ASSERT_TRUE(target.left && target.right);
  EXPECT_FALSE(target.joints_deg);
  EXPECT_FALSE(target.shown());
  const control::FeatureVector s =
      PoseFeaturesFromPoints(file, target, hal::CameraIntrinsics{}, hal::CameraIntrinsics{});
  for (int m = 0; m < control::kNumMarkers; ++m) {
    EXPECT_EQ(s(control::FeatureIndex(m, control::kUL)), 10.0 * (m + 1));
    EXPECT_EQ(s(control::FeatureIndex(m, control::kVL)), 10.0 * (m + 1) + 1);
    EXPECT_EQ(s(control::FeatureIndex(m, control::kUR)), 100.0 + 10.0 * (m + 1));
  }
  EXPECT_EQ(s(control::FeatureIndex(4, control::kVR)), 151.5);
}

TEST(ReachTarget, APostureInsideTheBoxIsTakenInRadians) {
  const fs::path file = Write("joints.yaml", "joints_deg: [-20, 40, 30, 80, 20, -10]\n");
  const PoseTargetFile target = LoadPoseTargetFile(file);
  ASSERT_TRUE(target.joints_deg);
  EXPECT_TRUE(target.shown()) << "a posture is shown unless the file says not";
  EXPECT_FALSE(LoadPoseTargetFile(
                   Write("predicted.yaml", "joints_deg: [-20, 40, 30, 80, 20, -10]\nshow: false\n"))
                   .shown());
  control::JointVector lo, hi;
  lo << -33, 37, 28, 70, 18, -35;
  hi << -13, 57, 53, 90, 45, -5;
  const control::JointVector q = PoseJoints(file, target, lo * kDeg, hi * kDeg);
  EXPECT_NEAR(q(0), -20 * kDeg, 1e-12);
  EXPECT_NEAR(q(5), -10 * kDeg, 1e-12);

  const fs::path outside = Write("outside.yaml", "joints_deg: [-20, 40, 60, 80, 20, -10]\n");
  EXPECT_NE(ErrorOf([&] { PoseJoints(outside, LoadPoseTargetFile(outside), lo * kDeg, hi * kDeg); })
                .find("outside.yaml: joints_deg[2] = 60 is outside the box the model was "
                      "babbled in [28, 53]"),
            std::string::npos);
}

TEST(ReachTarget, TheShippedTargetsLoadAndLieInsideTheSimulatorsBabblingBox) {
  control::JointVector lo, hi;  // config/icub-sim.yaml's controller.arm_box_*_deg
  lo << -33, 37, 28, 70, 18, -35;
  hi << -13, 57, 53, 90, 45, -5;
  int files = 0;
  for (const auto& entry :
       fs::directory_iterator(fs::path(CUBREACH_SOURCE_DIR) / "config/targets")) {
    SCOPED_TRACE(entry.path().string());
    const PoseTargetFile target = LoadPoseTargetFile(entry.path());
    if (target.joints_deg) {
      EXPECT_NO_THROW(PoseJoints(entry.path(), target, lo * kDeg, hi * kDeg));
    } else {
      EXPECT_NO_THROW(PoseFeaturesFromPoints(entry.path(), target, hal::CameraIntrinsics{},
                                             hal::CameraIntrinsics{}));
    }
    ++files;
  }
  EXPECT_GE(files, 1);
}

TEST(ReachTarget, ErrorsNameTheFileTheLineAndTheKey) {
  const fs::path four = Write("four.yaml",
                              "left: [[1, 1], [2, 2], [3, 3], [4, 4]]\n"
                              "right: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\n");
  const std::string e4 = ErrorOf([&] { LoadPoseTargetFile(four); });
  EXPECT_NE(e4.find("four.yaml:1"), std::string::npos) << e4;
  EXPECT_NE(e4.find("left"), std::string::npos) << e4;
  EXPECT_NE(e4.find("needs 5 points [u, v], one per marker (has 4)"), std::string::npos) << e4;

  const fs::path both =
      Write("both.yaml",
            "left: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\n"
            "right: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\njoints_deg: [0, 0, 0, 0, 0, 0]\n");
  EXPECT_NE(ErrorOf([&] { LoadPoseTargetFile(both); }).find("not both"), std::string::npos);
  const fs::path half = Write("half.yaml", "left: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\n");
  EXPECT_NE(ErrorOf([&] { LoadPoseTargetFile(half); }).find("left is given: right is needed too"),
            std::string::npos);
  const fs::path shown_points =
      Write("shown-points.yaml",
            "left: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\n"
            "right: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\nshow: true\n");
  const std::string es = ErrorOf([&] { LoadPoseTargetFile(shown_points); });
  EXPECT_NE(es.find("shown-points.yaml:3"), std::string::npos) << es;
  EXPECT_NE(es.find("only a posture (joints_deg) is shown"), std::string::npos) << es;
  const fs::path none = Write("none.yaml", "{}\n");
  EXPECT_NE(ErrorOf([&] { LoadPoseTargetFile(none); }).find("or joints_deg"), std::string::npos);
  const fs::path typo = Write("typo.yaml", "joint_deg: [0, 0, 0, 0, 0, 0]\n");
  const std::string et = ErrorOf([&] { LoadPoseTargetFile(typo); });
  EXPECT_NE(et.find("typo.yaml:1"), std::string::npos) << et;
  EXPECT_NE(et.find("joint_deg"), std::string::npos) << et;
  const fs::path short_joints = Write("short.yaml", "joints_deg: [0, 0, 0]\n");
  EXPECT_NE(ErrorOf([&] { LoadPoseTargetFile(short_joints); }).find("short.yaml:1"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              LoadPoseTargetFile(fs::path("/nonexistent/target.yaml"));
            }).find("/nonexistent/target.yaml"),
            std::string::npos);

  const fs::path out = Write("out.yaml",
                             "left: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]\n"
                             "right: [[1, 1], [2, 2], [330, 3], [4, 4], [5, 5]]\n");
  const std::string eo = ErrorOf([&] {
    PoseFeaturesFromPoints(out, LoadPoseTargetFile(out), hal::CameraIntrinsics{},
                           hal::CameraIntrinsics{});
  });
  EXPECT_NE(eo.find("out.yaml: right point 3 (330, 3) is outside the 320x240 image"),
            std::string::npos)
      << eo;
}

}  // namespace
}  // namespace cubreach::daemon
