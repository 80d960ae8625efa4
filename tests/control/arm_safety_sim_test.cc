// The arm's safety against the simulator's truth. The workspace guard: babbling over the arm's
// whole joint range (the limits less the margin, no box chosen to keep the hand up) touches the
// table, the physics says, without the guard, and never with it. A contact: a hold into a
// table the guard was not told about stops where the arm met it.

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/controller_cycle.h"
#include "control/safety/workspace_guard.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"

namespace cubreach::control {
namespace {

std::size_t Sz(int i) {
  return static_cast<std::size_t>(i);
}
constexpr double kDegToRad = std::numbers::pi / 180.0;

// The simulated robot of `scenario` (no ball: the table only), lock-step, not rendering, with
// its arm and head enabled.
struct SimArm {
  std::shared_ptr<sim::Simulation> simulation;
  std::unique_ptr<sim::SimRobot> robot;
  hal::JointGroup* arm{nullptr};
  hal::JointGroup* head{nullptr};
  explicit SimArm(sim::Scenario scenario) {
    scenario.ball.enabled = false;
    sim::SimulationOptions options;
    options.render = false;
    simulation = std::make_shared<sim::Simulation>(scenario, options);
    robot = sim::MakeSimRobot(simulation);
    arm = robot->joint_group(hal::kRightArm);
    head = robot->joint_group(hal::kHead);
    for (hal::JointGroup* g : {arm, head}) EXPECT_EQ(g->Enable(), hal::Status::kOk);
  }
};

struct BabbleRun {
  std::uint64_t table_steps{0};  ///< physics steps in which the robot touched the table
  BabblerStats stats{};
};

BabbleRun BabbleOverTheWholeRange(bool guarded, int num_poses) {
  sim::Scenario scenario;
  scenario.name = "default";
  SimArm sim_arm(scenario);
  auto& [simulation, robot, arm, head] = sim_arm;
  for (hal::JointGroup* g : {arm, head}) {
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

TEST(ArmSafetySim, AHoldIntoATableTheGuardDoesNotKnowStopsAtTheContact) {
  // The table 7 cm higher than the one the controller's guard was configured with.
  sim::Scenario scenario;
  scenario.name = "table-raised";
  scenario.table.top_centre[2] = 0.62;
  SimArm sim_arm(scenario);
  auto& [simulation, robot, arm, head] = sim_arm;
  const kinematics::IcubKinematics& kin = simulation->world().kinematics();

  // A posture of the demo's box whose hand is 10 cm deep in the raised table: found with a
  // guard whose table is 10 cm below the raised one. The controller's own guard is off: this is
  // an obstacle no config describes (the guard's own tests are above).
  WorkspaceGuardConfig deep;
  deep.table_top_centre_m = scenario.table.top_centre;
  deep.table_top_centre_m[2] -= 0.10;
  deep.table_clearance_m = 0.0;
  kinematics::HeadAngles head_rad{};
  for (std::size_t i = 0; i < 6; ++i) head_rad[i] = scenario.robot.head_deg[i] * kDegToRad;
  WorkspaceGuard below;
  below.Configure(kin, kinematics::Side::kRight, {}, head_rad, deep);
  ControllerConfig config;
  config.fixed_head_deg = scenario.robot.head_deg;
  config.workspace_guard.enabled = false;
  const BabblingConfig box;
  ModeRequest hold;
  hold.mode = Mode::kHold;
  hold.has_arm_target = true;
  bool found = false;
  std::mt19937 rng(3);
  for (int i = 0; i < 5000 && !found; ++i) {
    for (int j = 0; j < kNumModelJoints; ++j) {
      hold.arm_target[Sz(j)] = std::uniform_real_distribution<double>(box.box_min_deg[Sz(j)],
                                                                      box.box_max_deg[Sz(j)])(rng) *
                               kDegToRad;
    }
    hold.arm_target[6] = 0.0;
    const Clearance c = below.Check(hold.arm_target);
    found = c.obstacle == GuardObstacle::kTable && c.distance_m == 0.0 &&
            c.part == kinematics::ArmPart::kHand;
  }
  ASSERT_TRUE(found);
  hold.head_target = head_rad;
  hold.has_head_target = true;

  Controller controller(config, kin, sim::EyeIntrinsics(scenario.cameras), arm, head);
  ControllerCycle cycle(&controller, arm, head);
  hold.id = 1;
  ASSERT_TRUE(controller.RequestMode(hold));
  ControllerStatus status;
  const std::int64_t period_ns = 2'000'000;
  const std::uint64_t touching_before = simulation->world().contacts().robot_static_steps;
  for (int i = 0; i < 5000 && status.done_id != 1; ++i) {
    cycle.Run(robot->now_ns(), 2e-3);
    robot->Step(period_ns);
    controller.PollStatus(&status);
  }
  ASSERT_EQ(status.done_id, 1u) << ToString(status.mode) << " " << ToString(status.phase) << " "
                                << status.request_id << " " << hal::ToString(status.hal_status)
                                << " cycle " << status.cycle;
  EXPECT_EQ(status.phase, Phase::kFailed);
  EXPECT_EQ(status.outcome, Outcome::kContact);
  EXPECT_EQ(status.contacts, 1);
  EXPECT_GE(status.last_contact_error_deg, config.contact_error_deg);
  std::printf(
      "contact: arm joint %d %.1f deg behind its set-point; the arm touched the table in %llu "
      "steps\n",
      status.last_contact_joint, status.last_contact_error_deg,
      static_cast<unsigned long long>(simulation->world().contacts().robot_static_steps -
                                      touching_before));
  // The physics says the hand did meet the table, and once stopped the arm no longer pushes:
  // its set-points stay where it was when it stopped, within the free motion's lag.
  EXPECT_GT(simulation->world().contacts().robot_static_steps, touching_before);
  for (int i = 0; i < 500; ++i) {
    cycle.Run(robot->now_ns(), 2e-3);
    robot->Step(period_ns);
    controller.PollStatus(&status);
  }
  const int group = simulation->world().FindGroup(hal::kRightArm);
  ASSERT_GE(group, 0);
  const sim::GroupCommand& sent = simulation->world().command(static_cast<std::size_t>(group));
  for (std::size_t j = 0; j < 7; ++j) {
    EXPECT_LT(std::abs(sent.position[j] - status.arm[j]), 1.0 * kDegToRad) << "joint " << j;
  }
  EXPECT_EQ(status.outcome, Outcome::kContact);
}

}  // namespace
}  // namespace cubreach::control
