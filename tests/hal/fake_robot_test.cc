#include "hal/fake/fake_robot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "control/safety/fault_monitor.h"
#include "core/config_schema.h"

namespace cubreach::hal::fake {
namespace {

TEST(FakeRobot, DirectModeTracksSetPointsWithinLimits) {
  FakeRobot robot(FakeRobotOptions{});
  JointGroup* arm = robot.joint_group(kRightArm);
  ASSERT_NE(arm, nullptr);
  JointState state;
  state.Resize(arm->num_joints());
  std::vector<double> target(arm->num_joints(), 0.5);
  EXPECT_EQ(arm->WritePositions(target), Status::kNotEnabled);
  ASSERT_EQ(arm->Enable(), Status::kOk);
  ASSERT_EQ(arm->SetControlMode(ControlMode::kDirect), Status::kOk);
  target.back() = 10.0;  // beyond the 1.5 rad limit
  ASSERT_EQ(arm->WritePositions(target), Status::kOk);
  for (int i = 0; i < 2000; ++i) robot.Step(1'000'000);
  ASSERT_EQ(arm->Read(&state), Status::kOk);
  EXPECT_NEAR(state.position[0], 0.5, 1e-6);
  EXPECT_DOUBLE_EQ(state.position.back(), 1.5);
  EXPECT_EQ(state.stamp_ns, 2'000'000'000);
}

TEST(FakeRobot, PositionModeMovesAtTheReferenceSpeed) {
  FakeRobot robot(FakeRobotOptions{});
  JointGroup* arm = robot.joint_group(kRightArm);
  arm->Enable();
  arm->SetControlMode(ControlMode::kPosition);
  std::vector<double> speeds(arm->num_joints(), 0.2);
  ASSERT_EQ(arm->SetReferenceVelocities(speeds), Status::kOk);
  std::vector<double> target(arm->num_joints(), 1.0);
  arm->WritePositions(target);
  for (int i = 0; i < 1000; ++i) robot.Step(1'000'000);  // 1 s at 0.2 rad/s
  JointState state;
  state.Resize(arm->num_joints());
  arm->Read(&state);
  EXPECT_NEAR(state.position[0], 0.2, 1e-9);
  EXPECT_NEAR(state.velocity[0], 0.2, 1e-9);
}

TEST(FakeRobot, OptionsHoldAtMostTheGroupsTheDaemonMonitors) {
  const auto groups = [](int n) {
    std::string text = "groups:\n";
    for (int g = 0; g < n; ++g) text += fmt::format("  g{}: {{num_joints: 2}}\n", g);
    return text;
  };
  constexpr int kMax = control::kMaxMonitoredGroups;
  EXPECT_EQ(config::LoadString<FakeRobotOptions>(groups(kMax), "fake.yaml").groups.size(),
            static_cast<std::size_t>(kMax));
  try {
    config::LoadString<FakeRobotOptions>(groups(kMax + 1), "fake.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "fake.yaml");
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key(), "groups");
    EXPECT_EQ(
        e.message(),
        fmt::format("expected at most {} entries (groups cubreachd runs), got {}", kMax, kMax + 1));
  }
}

TEST(FakeRobot, RejectsNanAndWrongSizes) {
  FakeRobot robot(FakeRobotOptions{});
  JointGroup* arm = robot.joint_group(kRightArm);
  arm->Enable();
  arm->SetControlMode(ControlMode::kDirect);
  std::vector<double> bad(arm->num_joints(), 0.0);
  bad[2] = std::nan("");
  EXPECT_EQ(arm->WritePositions(bad), Status::kInvalidArgument);
  EXPECT_EQ(arm->WritePositions(std::vector<double>(3, 0.0)), Status::kInvalidArgument);
}

TEST(FakeRobot, InjectedFaultsAreReported) {
  FakeRobot robot(FakeRobotOptions{});
  FakeJointGroup* arm = robot.fake_group(kRightArm);
  arm->InjectFault(3, kFaultSilent | kFaultBusOff);
  JointState state;
  state.Resize(arm->num_joints());
  EXPECT_EQ(arm->Read(&state), Status::kFault);
  EXPECT_EQ(state.faults[3], kFaultSilent | kFaultBusOff);
  EXPECT_EQ(DescribeFaults(state.any_fault()), "silent, bus-off");
  arm->ClearFaults();
  EXPECT_EQ(arm->Read(&state), Status::kOk);
}

TEST(FakeRobot, CamerasServePushedFramesInOrderAndReportDisconnection) {
  FakeRobot robot(FakeRobotOptions{});
  FakeStereoCamera* cameras = robot.fake_cameras();
  ASSERT_NE(cameras, nullptr);
  StereoFrame frame;
  EXPECT_EQ(cameras->Grab(&frame, 1'000'000), Status::kTimeout);
  StereoFrame pushed;
  pushed.left = cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3));
  pushed.right = pushed.left.clone();
  cameras->Push(pushed);
  ASSERT_EQ(cameras->Grab(&frame, 1'000'000), Status::kOk);
  EXPECT_EQ(frame.sequence, 1u);
  EXPECT_EQ(frame.left.at<cv::Vec3b>(10, 10), cv::Vec3b(1, 2, 3));
  cameras->Disconnect();
  EXPECT_EQ(cameras->Grab(&frame, 1'000'000), Status::kFault);
}

}  // namespace
}  // namespace cubreach::hal::fake
