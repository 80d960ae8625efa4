// The workspace guard against the simulator's truth: babbling over the arm's whole joint range
// (the limits less the margin, no box chosen to keep the hand up) touches the table, the
// physics says, without the guard, and never with it.

#include <algorithm>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "control/babbling/babbler.h"
#include "control/safety/workspace_guard.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"

namespace cubreach::control {
namespace {

std::size_t Sz(int i) {
  return static_cast<std::size_t>(i);
}

struct BabbleRun {
  std::uint64_t table_steps{0};  ///< physics steps in which the robot touched the table
  BabblerStats stats{};
};

BabbleRun BabbleOverTheWholeRange(bool guarded, int num_poses) {
  sim::Scenario scenario;
  scenario.name = "default";
  scenario.ball.enabled = false;  // the table only
  sim::SimulationOptions sopt;
  sopt.render = false;
  auto simulation = std::make_shared<sim::Simulation>(scenario, sopt);
  auto robot = sim::MakeSimRobot(simulation);
  hal::JointGroup* arm = robot->joint_group(hal::kRightArm);
  hal::JointGroup* head = robot->joint_group(hal::kHead);
  for (hal::JointGroup* g : {arm, head}) {
    EXPECT_EQ(g->Enable(), hal::Status::kOk);
    EXPECT_EQ(g->SetControlMode(hal::ControlMode::kPosition), hal::Status::kOk);
  }
  hal::JointState arm_state, head_state;
  arm_state.Resize(arm->num_joints());
  head_state.Resize(head->num_joints());
  head->Read(&head_state);
  EXPECT_EQ(head->WritePositions(head_state.position), hal::Status::kOk);

  WorkspaceGuardConfig gc;
  gc.table_top_centre_m = scenario.table.top_centre;
  gc.table_top_size_m = scenario.table.top_size;
  WorkspaceGuard guard;
  kinematics::HeadAngles head_now{};
  std::copy_n(head_state.position.begin(), 6, head_now.begin());
  guard.Configure(simulation->world().kinematics(), kinematics::Side::kRight, {}, head_now, gc);

  BabblingConfig bc;
  bc.num_poses = num_poses;
  bc.sampling = BabblingSampling::kUniform;
  bc.seed = 4;
  const std::vector<hal::JointLimits> limits(arm->limits().begin(), arm->limits().end());
  for (int j = 0; j < kNumModelJoints; ++j) {  // clipped to the limits less the margin
    bc.box_min_deg[Sz(j)] = -180.0;
    bc.box_max_deg[Sz(j)] = 180.0;
  }
  bc.contact_error_deg = 0.0;   // the physics is the judge here, not the babbler's lag test
  bc.capture_timeout_s = 0.02;  // no cameras: each pose gives up its capture at once
  Babbler babbler(bc, limits, nullptr, {}, nullptr, guarded ? &guard : nullptr);
  babbler.Start();
  ArmCommand cmd;
  const std::int64_t period_ns = 1'000'000;
  while (!babbler.done() && simulation->healthy()) {
    arm->Read(&arm_state);
    head->Read(&head_state);
    BabblerInput in{
        robot->now_ns(), arm_state.position, arm_state.velocity, head_state.position, nullptr, {}};
    babbler.Cycle(in, &cmd);
    EXPECT_EQ(ApplyArmCommand(cmd, arm), hal::Status::kOk);
    robot->Step(period_ns);
  }
  EXPECT_TRUE(simulation->healthy()) << simulation->failure();
  return {simulation->world().contacts().robot_static_steps, babbler.stats()};
}

TEST(WorkspaceGuardSim, BabblingOverTheWholeRangeNeverTouchesTheTable) {
  constexpr int kPoses = 100;
  const BabbleRun free = BabbleOverTheWholeRange(false, kPoses);
  const BabbleRun guarded = BabbleOverTheWholeRange(true, kPoses);
  std::printf("unguarded: %llu steps touching the table; guarded: %llu, %lld of %d poses refused\n",
              static_cast<unsigned long long>(free.table_steps),
              static_cast<unsigned long long>(guarded.table_steps),
              static_cast<long long>(guarded.stats.skipped_unsafe), kPoses);
  EXPECT_GT(free.table_steps, 0u) << "the range reaches the table: the test could not fail";
  EXPECT_EQ(free.stats.skipped_unsafe, 0);
  EXPECT_EQ(guarded.table_steps, 0u);
  EXPECT_GT(guarded.stats.skipped_unsafe, 0);
  // The guard leaves most of the range to learn from.
  EXPECT_GT(guarded.stats.poses_visited, kPoses / 4);
}

}  // namespace
}  // namespace cubreach::control
