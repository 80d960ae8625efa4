// The daemon's cycle driving the `can` backend's lifecycle (hal/lifecycle.h), against virtual
// boards through a real kernel's vcan (run-in-uml.sh) and, on the host, the in-process
// MemoryBus: a board silenced and then restored is configured again by the backend, but its
// group rejoins only by the `hold` that acknowledges the fault, and without a set-point jump
// (the first position command equals the measured position).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "apps/cubreachd/daemon_cycle.h"
#include "drivers/icub_can/can_backend.h"
#include "rt/clock.h"
#include "tests/can/rig.h"

namespace cubreach::daemon {
namespace {

using namespace std::chrono_literals;
using icub_can::can_testing::DrainMessages;
using icub_can::can_testing::Rig;
using icub_can::can_testing::Transport;

// The daemon's cycle run on the test thread at about 1 ms, as cubreachd's loop runs it.
class InlineLoop {
 public:
  InlineLoop(DaemonCycle* cycle, hal::Robot* robot) : cycle_(cycle), robot_(robot) {}

  void Once() {
    rt::CycleInfo info;
    info.cycle = next_++;
    info.wake_ns = rt::MonotonicNanos();
    info.deadline_ns = info.wake_ns;
    info.period_ns = 1'000'000;
    cycle_->Run(info);
    robot_->Step(info.period_ns);
    std::this_thread::sleep_for(1ms);
  }
  // Runs cycles until `done` holds after one (true), or for `max_cycles` (false).
  template <typename Predicate>
  bool Until(Predicate done, int max_cycles = 5000) {
    for (int i = 0; i < max_cycles; ++i) {
      Once();
      if (done()) return true;
    }
    return false;
  }
  // Submits `trigger` and runs cycles until the loop decided it.
  std::optional<Decision> Decide(Trigger trigger) {
    const std::uint64_t id = cycle_->Submit(trigger);
    std::optional<Decision> decision;
    Until([&] {
      if (auto answer = cycle_->TakeDecision(id)) decision = answer->decision;
      return decision.has_value();
    });
    return decision;
  }

 private:
  DaemonCycle* cycle_;
  hal::Robot* robot_;
  std::uint64_t next_{0};
};

class CanLifecycle : public ::testing::TestWithParam<Transport> {};

TEST_P(CanLifecycle, ARestoredBoardRejoinsOnlyOnHoldAndItsFirstCommandIsWhereItIs) {
  Rig rig(GetParam(), icub_can::can_testing::ExampleBuses());
  icub_can::CanRobot& robot = rig.Host();
  std::vector<hal::JointGroup*> groups;
  std::size_t arm_index = 0;
  for (const std::string& name : robot.joint_group_names()) {
    if (name == hal::kRightArm) arm_index = groups.size();
    groups.push_back(robot.joint_group(name));
  }
  hal::JointGroup* arm = groups[arm_index];
  const icub_can::CanJointGroup& can_arm = *robot.can_group(hal::kRightArm);
  // As cubreachd starts: enabled, configured, activated.
  for (hal::JointGroup* g : groups) ASSERT_EQ(g->Enable(), hal::Status::kOk) << g->name();
  ASSERT_EQ(robot.Configure().status, hal::Status::kOk);
  for (hal::JointGroup* g : groups) ASSERT_EQ(g->Activate(), hal::Status::kOk) << g->name();
  DaemonTunables tunables;
  // In FAULT the joints go idle and stay where they stopped: the arm is not where it was last
  // told to go when its board comes back.
  tunables.safety.safe_state = control::SafeStateAction::kIdle;
  DaemonCycle cycle(groups, tunables, nullptr);
  InlineLoop loop(&cycle, &robot);
  const auto state = [&] { return cycle.supervisor().state(); };
  const auto arm_state = [&] { return cycle.joint_states()[arm_index]; };
  // What `status` says of the arm's lifecycle (published by the cycle that ran last).
  const auto status_lifecycle = [&] { return cycle.status().groups[arm_index].lifecycle; };

  // Held (a stall at the start would fault: the hold acknowledges it once it has gone).
  ASSERT_TRUE(loop.Until(
      [&] {
        const std::optional<Decision> d = loop.Decide(Trigger::kHold);
        return d && d->accepted && state() == SupervisorState::kHold;
      },
      20));
  for (int i = 0; i < 300; ++i) loop.Once();  // a hold at a limit is on its way into the box
  // On its way to the far end of board 2's joints' ranges (10 deg/s) when the board falls
  // silent.
  std::vector<double> target = arm_state().position;
  for (std::size_t j : {2u, 3u}) {
    const hal::JointLimits& l = arm->limits()[j];
    const double margin = 0.1 * (l.max_position - l.min_position);
    target[j] = target[j] < 0.5 * (l.min_position + l.max_position) ? l.max_position - margin
                                                                    : l.min_position + margin;
  }
  ASSERT_EQ(arm->WritePositions(target), hal::Status::kOk);
  for (int i = 0; i < 100; ++i) loop.Once();
  rig.boards().SilenceBoard("vcan0", 2, true);
  ASSERT_TRUE(loop.Until([&] {
    return state() == SupervisorState::kFault && arm->lifecycle() == hal::Lifecycle::kError;
  }));
  EXPECT_EQ(arm->WritePositions(target), hal::Status::kFault);
  loop.Once();
  EXPECT_EQ(status_lifecycle(), hal::Lifecycle::kError);

  auto tap = rig.Tap("vcan0");
  rig.boards().SilenceBoard("vcan0", 2, false);
  // Heard and configured again: no joint faults, but the arm stays out, and so does the
  // daemon's FAULT, until a command acknowledges it.
  ASSERT_TRUE(loop.Until([&] {
    EXPECT_EQ(state(), SupervisorState::kFault);
    EXPECT_NE(arm->lifecycle(), hal::Lifecycle::kActive);
    return arm->lifecycle() == hal::Lifecycle::kInactive &&
           arm_state().any_fault() == hal::kNoFault;
  })) << hal::DescribeFaults(arm_state().any_fault());
  EXPECT_EQ(robot.boards_restored(), 1u);
  for (int i = 0; i < 200; ++i) {
    loop.Once();
    ASSERT_EQ(state(), SupervisorState::kFault) << "cycle " << i;
    ASSERT_EQ(arm->lifecycle(), hal::Lifecycle::kInactive) << "cycle " << i;
  }
  EXPECT_EQ(arm->WritePositions(arm_state().position), hal::Status::kNotEnabled);
  EXPECT_EQ(status_lifecycle(), hal::Lifecycle::kInactive);
  int limits_sent = 0;
  for (const icub_can::Message& m : DrainMessages(*tap)) {
    if (const auto* c = std::get_if<icub_can::SetMinPosition>(&m)) limits_sent += c->to.board == 2;
  }
  EXPECT_EQ(limits_sent, 2) << "board 2's two joints configured again";

  // `hold` acknowledges the fault and activates the arm in the same cycle.
  const std::optional<Decision> held = loop.Decide(Trigger::kHold);
  ASSERT_TRUE(held.has_value());
  EXPECT_TRUE(held->accepted) << held->reason;
  EXPECT_EQ(state(), SupervisorState::kHold);
  EXPECT_EQ(arm->lifecycle(), hal::Lifecycle::kActive);
  EXPECT_EQ(status_lifecycle(), hal::Lifecycle::kActive);
  const std::vector<double> measured = arm_state().position;  // in the hold's cycle
  std::array<std::optional<std::int32_t>, 2> first_move;
  for (const icub_can::Message& m : DrainMessages(*tap)) {
    const auto* move = std::get_if<icub_can::PositionMove>(&m);
    if (move != nullptr && move->to.board == 2 && !first_move[move->to.axis]) {
      first_move[move->to.axis] = move->target_ticks;
    }
  }
  for (std::size_t axis : {0u, 1u}) {
    const std::size_t j = 2 + axis;
    ASSERT_TRUE(first_move[axis].has_value()) << "no POSITION_MOVE to board 2 axis " << axis;
    EXPECT_LE(std::abs(*first_move[axis] -
                       icub_can::RadiansToTicks(measured[j], can_arm.joint_config(j))),
              1)
        << "joint " << j << ": the first command is where the joint was measured";
    // Where it was going before the silence is elsewhere: a stale set-point would jump.
    EXPECT_GT(std::abs(measured[j] - target[j]), 0.05) << "joint " << j;
  }
}

INSTANTIATE_TEST_SUITE_P(Vcan, CanLifecycle, ::testing::Values(Transport::kVcan));
INSTANTIATE_TEST_SUITE_P(Memory, CanLifecycle, ::testing::Values(Transport::kMemory));

}  // namespace
}  // namespace cubreach::daemon
