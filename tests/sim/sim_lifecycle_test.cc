// The `sim` backend's lifecycle (hal/lifecycle.h): inactive until enabled, commands refused
// while inactive, and Activate starting the set-points from the measured positions, so that a
// direct-mode set-point written before the group went inactive does not pull the joint back.

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "sim/sim_robot.h"
#include "sim/simulation.h"

namespace cubreach::sim {
namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(SimLifecycle, InactiveRefusesCommandsAndActivateStartsFromTheMeasuredPositions) {
  auto sim = std::make_shared<Simulation>(Scenario{}, SimulationOptions{false, 1.0, false, false});
  auto robot = MakeSimRobot(sim);
  hal::JointGroup& arm = *robot->joint_group("right_arm");
  hal::JointState state;
  state.Resize(arm.num_joints());
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  EXPECT_EQ(arm.lifecycle(), hal::Lifecycle::kInactive);
  EXPECT_EQ(arm.Activate(), hal::Status::kNotEnabled);
  ASSERT_EQ(arm.Enable(), hal::Status::kOk);
  EXPECT_EQ(arm.lifecycle(), hal::Lifecycle::kActive);

  // A direct-mode set-point: the elbow goes there.
  ASSERT_EQ(arm.SetControlMode(hal::ControlMode::kDirect), hal::Status::kOk);
  std::vector<double> old_setpoint(state.position.begin(), state.position.end());
  old_setpoint[3] -= 0.2;
  ASSERT_EQ(arm.WritePositions(old_setpoint), hal::Status::kOk);
  for (int i = 0; i < 50; ++i) robot->Step(10 * kMs);
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  ASSERT_NEAR(state.position[3], old_setpoint[3], 1e-3);
  // Then on, in velocity mode, away from it.
  ASSERT_EQ(arm.SetControlMode(hal::ControlMode::kVelocity), hal::Status::kOk);
  std::vector<double> v(arm.num_joints(), 0.0);
  v[3] = 0.3;
  for (int i = 0; i < 50; ++i) {
    ASSERT_EQ(arm.WriteVelocities(v), hal::Status::kOk);
    robot->Step(10 * kMs);
  }
  v[3] = 0.0;
  ASSERT_EQ(arm.WriteVelocities(v), hal::Status::kOk);
  for (int i = 0; i < 10; ++i) robot->Step(10 * kMs);

  ASSERT_EQ(arm.Deactivate(), hal::Status::kOk);
  EXPECT_EQ(arm.lifecycle(), hal::Lifecycle::kInactive);
  EXPECT_EQ(arm.WriteVelocities(v), hal::Status::kNotEnabled);
  EXPECT_EQ(arm.WritePositions(old_setpoint), hal::Status::kNotEnabled);
  // Recorded while inactive, taken at Activate.
  ASSERT_EQ(arm.SetControlMode(hal::ControlMode::kDirect), hal::Status::kOk);
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  const double measured = state.position[3];
  ASSERT_GT(std::abs(measured - old_setpoint[3]), 0.1) << "the elbow moved on";
  ASSERT_EQ(arm.Activate(), hal::Status::kOk);
  EXPECT_EQ(arm.lifecycle(), hal::Lifecycle::kActive);
  EXPECT_EQ(arm.control_mode(), hal::ControlMode::kDirect);
  for (int i = 0; i < 30; ++i) robot->Step(10 * kMs);
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  EXPECT_NEAR(state.position[3], measured, 0.01)
      << "held where it was, not pulled back to " << old_setpoint[3];
  EXPECT_EQ(arm.WritePositions(std::vector<double>(state.position.begin(), state.position.end())),
            hal::Status::kOk);
}

}  // namespace
}  // namespace cubreach::sim
