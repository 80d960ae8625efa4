// The daemon's cycle on the fake backend: a faulted joint puts it in FAULT within the cycle,
// the arm is commanded to its safe state in that cycle, `status` shows the cause, and only a
// command whose fault has gone recovers. Also through the control socket with the loop
// running on its own thread, as in cubreachd.

#include "apps/cubreachd/daemon_cycle.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <new>
#include <optional>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/status_json.h"
#include "hal/fake/fake_robot.h"
#include "rt/clock.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::daemon {
namespace {

using namespace std::chrono_literals;

// Formats the queued events as cubreachd's log thread does, into a string.
std::string DrainToText(rt::EventLog& events) {
  std::ostringstream text;
  auto logger = std::make_shared<spdlog::logger>(
      "daemon-cycle-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(text));
  logger->set_pattern("%v");
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);
  events.Drain();
  spdlog::set_default_logger(previous);
  return text.str();
}

// The fake robot with an arm and a head, powered and in position mode, away from zero.
struct Rig {
  hal::fake::FakeRobot robot{hal::fake::FakeRobotOptions{}};
  hal::fake::FakeJointGroup* arm{robot.fake_group("right_arm")};
  std::vector<hal::JointGroup*> groups;
  std::uint64_t next_cycle{0};

  Rig() {
    for (const std::string& name : robot.joint_group_names()) {
      groups.push_back(robot.joint_group(name));
      groups.back()->Enable();
    }
    const std::vector<double> pose{0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
    arm->SetPositions(pose);
  }
  static control::FaultMonitorConfig Config(control::SafeStateAction action) {
    control::FaultMonitorConfig config;
    config.safe_state = action;
    config.overrun_streak = 3;
    return config;
  }
  rt::CycleInfo Next(std::int64_t missed = 0) {
    rt::CycleInfo info;
    info.cycle = next_cycle++;
    info.period_ns = 1'000'000;
    info.missed_periods = missed;
    return info;
  }
  // One cycle as cubreachd's loop runs it.
  void Cycle(DaemonCycle& cycle, std::int64_t missed = 0) {
    cycle.Run(Next(missed));
    robot.Step(1'000'000);
  }
};

TEST(DaemonCycle, HealthyCyclesStayIdleAndPublishTheStatus) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  EXPECT_FALSE(cycle.status().running);
  for (int i = 0; i < 20; ++i) rig.Cycle(cycle);
  const DaemonStatus& s = cycle.status();
  EXPECT_TRUE(s.running);
  EXPECT_EQ(s.cycle, 19u);
  EXPECT_EQ(s.state, SupervisorState::kIdle);
  EXPECT_FALSE(s.fault.faulted());
  EXPECT_EQ(s.num_transitions, 0u);
  ASSERT_EQ(s.num_groups, 2);
  const nlohmann::json j = StatusToJson(s);
  EXPECT_EQ(j["state"], "IDLE");
  EXPECT_TRUE(j["fault"].is_null());
  EXPECT_EQ(j["groups"].size(), 2u);
  EXPECT_EQ(j["groups"][1]["name"], "right_arm");
  EXPECT_EQ(j["groups"][1]["faults"], "none");
}

TEST(DaemonCycle, FaultedJointForcesFaultAndHoldsTheArmWithinTheCycle) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  for (int i = 0; i < 5; ++i) rig.Cycle(cycle);
  ASSERT_EQ(rig.arm->control_mode(), hal::ControlMode::kIdle);
  const std::size_t commands_before = rig.arm->commands_written();

  rig.arm->InjectFault(3, hal::kFaultSilent | hal::kFaultBusOff);
  const rt::CycleInfo faulted = rig.Next();
  cycle.Run(faulted);
  // Within that very cycle: FAULT, and the arm in position mode at its measured positions.
  EXPECT_EQ(cycle.supervisor().state(), SupervisorState::kFault);
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition);
  EXPECT_EQ(rig.arm->commands_written(), commands_before + 1);
  const std::vector<double> measured = cycle.joint_states()[1].position;
  EXPECT_EQ(rig.arm->last_command(), measured);
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[6], 0.7);

  const DaemonStatus& s = cycle.status();
  EXPECT_EQ(s.state, SupervisorState::kFault);
  EXPECT_EQ(s.fault.cause, control::FaultCause::kJointFault);
  EXPECT_EQ(s.fault.cycle, faulted.cycle);
  const nlohmann::json j = StatusToJson(s);
  EXPECT_EQ(j["state"], "FAULT");
  EXPECT_EQ(j["fault"]["cause"], "joint fault");
  EXPECT_EQ(j["fault"]["description"], "right_arm joint 3: silent, bus-off");
  EXPECT_EQ(j["fault"]["cycle"], faulted.cycle);
  EXPECT_EQ(j["safe_state"], "hold");
  EXPECT_EQ(j["groups"][1]["faults"], "silent, bus-off");
  EXPECT_EQ(j["groups"][1]["mode"], std::string(hal::ToString(hal::ControlMode::kPosition)));
  ASSERT_EQ(j["transitions"].size(), 1u);
  EXPECT_EQ(j["transitions"][0]["from"], "IDLE");
  EXPECT_EQ(j["transitions"][0]["to"], "FAULT");
  EXPECT_EQ(j["transitions"][0]["cause"], "fault");
  EXPECT_EQ(j["transitions"][0]["fault"], "joint fault");

  // The safe state is commanded once, not every cycle, and the fault stays latched after the
  // board recovers.
  rig.arm->ClearFaults();
  for (int i = 0; i < 10; ++i) rig.Cycle(cycle);
  EXPECT_EQ(rig.arm->commands_written(), commands_before + 1);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  EXPECT_EQ(cycle.status().fault.text(), "right_arm joint 3: silent, bus-off");
}

TEST(DaemonCycle, IdleSafeStateIdlesEveryGroup) {
  Rig rig;
  for (hal::JointGroup* g : rig.groups) g->SetControlMode(hal::ControlMode::kPosition);
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kIdle), nullptr);
  rig.Cycle(cycle);
  rig.robot.fake_group("head")->InjectFault(0, hal::kFaultDevice);
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  for (hal::JointGroup* g : rig.groups)
    EXPECT_EQ(g->control_mode(), hal::ControlMode::kIdle) << g->name();
  EXPECT_EQ(StatusToJson(cycle.status())["fault"]["description"], "head joint 0: device fault");
}

TEST(DaemonCycle, OverrunStreakFaults) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  rig.Cycle(cycle, 1);
  rig.Cycle(cycle, 2);
  rig.Cycle(cycle, 0);
  rig.Cycle(cycle, 1);
  rig.Cycle(cycle, 1);
  EXPECT_EQ(cycle.status().state, SupervisorState::kIdle);
  rig.Cycle(cycle, 1);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  EXPECT_EQ(cycle.status().fault.cause, control::FaultCause::kOverrunStreak);
}

TEST(DaemonCycle, RecoveryOnlyByACommandAndOnlyOnceTheCauseHasGone) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  rig.arm->InjectFault(0, hal::kFaultSilent);
  rig.Cycle(cycle);
  ASSERT_EQ(cycle.status().state, SupervisorState::kFault);

  // While the board is still silent, hold is refused and the state stays FAULT.
  std::uint64_t id = cycle.Submit(Trigger::kHold);
  ASSERT_NE(id, 0u);
  rig.Cycle(cycle);
  std::optional<DecisionMessage> answer = cycle.TakeDecision(id);
  ASSERT_TRUE(answer);
  EXPECT_FALSE(answer->decision.accepted);
  EXPECT_STREQ(answer->decision.reason, "the fault persists");
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);

  // Two acknowledgements in one cycle: the second is refused, not slipped past the check.
  const std::uint64_t first = cycle.Submit(Trigger::kIdle);
  const std::uint64_t second = cycle.Submit(Trigger::kHold);
  rig.Cycle(cycle);
  // The second is answered first: the first waits for the check.
  answer = cycle.TakeDecision(second);
  ASSERT_TRUE(answer);
  EXPECT_FALSE(answer->decision.accepted);
  EXPECT_STREQ(answer->decision.reason, "another acknowledgement is pending");
  answer = cycle.TakeDecision(first);
  ASSERT_TRUE(answer);
  EXPECT_STREQ(answer->decision.reason, "the fault persists");
  EXPECT_EQ(cycle.status().num_transitions, 1u) << "FAULT was never left";

  // Other commands are refused in FAULT.
  id = cycle.Submit(Trigger::kBabble);
  rig.Cycle(cycle);
  answer = cycle.TakeDecision(id);
  ASSERT_TRUE(answer);
  EXPECT_FALSE(answer->decision.accepted);

  // Once it speaks again, hold recovers, holding where the arm is now.
  rig.arm->ClearFaults();
  for (int i = 0; i < 5; ++i) rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault) << "no recovery without a command";
  id = cycle.Submit(Trigger::kHold);
  rig.Cycle(cycle);
  answer = cycle.TakeDecision(id);
  ASSERT_TRUE(answer);
  EXPECT_TRUE(answer->decision.accepted);
  const DaemonStatus& s = cycle.status();
  EXPECT_EQ(s.state, SupervisorState::kHold);
  EXPECT_FALSE(s.fault.faulted());
  EXPECT_EQ(s.last_fault.cause, control::FaultCause::kJointFault) << "the cause stays shown";
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition);
  ASSERT_EQ(s.num_recent_transitions, 2u);
  EXPECT_EQ(s.transitions[0].from, SupervisorState::kFault);
  EXPECT_EQ(s.transitions[0].to, SupervisorState::kHold);

  // Idle goes through the supervisor too.
  id = cycle.Submit(Trigger::kIdle);
  rig.Cycle(cycle);
  ASSERT_TRUE(cycle.TakeDecision(id));
  EXPECT_EQ(cycle.status().state, SupervisorState::kIdle);
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kIdle);
}

// The log line names what `status` names: the group, the joint and its flags, not numbers.
TEST(DaemonCycle, TheFaultEventNamesTheGroupTheJointAndTheFlags) {
  Rig rig;
  rt::EventLog events;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), &events);
  rig.Cycle(cycle);
  rig.arm->InjectFault(3, hal::kFaultSilent | hal::kFaultBusOff);
  rig.Cycle(cycle);
  ASSERT_EQ(cycle.status().state, SupervisorState::kFault);
  const std::string log = DrainToText(events);
  EXPECT_NE(log.find("fault at cycle 1: joint fault in right_arm joint 3 (right_arm_3): silent, "
                     "bus-off"),
            std::string::npos)
      << log;
}

TEST(DaemonCycle, RunNeverAllocates) {
  Rig rig;
  // Beyond the allowed box: the hold is stepped into it over the next cycles.
  rig.arm->SetPositions(std::vector<double>{1.49, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7});
  rt::EventLog events;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), &events);
  rig.Cycle(cycle);  // first touches outside the count
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  for (int i = 0; i < 50; ++i) cycle.Run(rig.Next());
  rig.arm->InjectFault(2, hal::kFaultDevice);
  for (int i = 0; i < 5; ++i) cycle.Run(rig.Next());
  test_support::CountAllocations(false);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  const std::uint64_t id = cycle.Submit(Trigger::kHold);
  rig.arm->ClearFaults();
  test_support::CountAllocations(true);
  for (int i = 0; i < 5; ++i) cycle.Run(rig.Next());
  test_support::CountAllocations(false);
  ASSERT_TRUE(cycle.TakeDecision(id));
  EXPECT_EQ(cycle.status().state, SupervisorState::kHold);
  EXPECT_GT(rig.arm->commands_written(), 5u) << "the hold was stepped while counting";

  // A reload taken by the loop, then a shutdown (built off the loop, applied in it).
  DaemonTunables tunables;
  tunables.safety.overrun_streak = 9;
  tunables.limits.max_velocity_deg_s = 10.0;
  const std::uint64_t generation = cycle.Retune(tunables);
  cycle.RequestShutdown();
  test_support::CountAllocations(true);
  for (int i = 0; i < 5; ++i) cycle.Run(rig.Next());
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
  EXPECT_EQ(cycle.status().tunables_generation, generation);
  EXPECT_TRUE(cycle.shutdown_done());
}

// Every set-point the daemon writes stays inside the joints' limits (less the margin) and
// moves no faster than the speed limit, the hold included.
TEST(DaemonCycle, TheHoldGoesThroughTheSetpointLimiter) {
  Rig rig;
  // The fake's joints span [-1.5, 1.5] rad at 1 rad/s; the default limits keep set-points
  // 3 deg inside and at half that speed (0.5 rad/s, under the 60 deg/s cap).
  const double box_hi = 1.5 - 3.0 * M_PI / 180.0;
  rig.arm->SetPositions(std::vector<double>{1.49, 0.2, 0.3, 0.4, 0.5, 0.6, -1.499});
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  EXPECT_DOUBLE_EQ(cycle.limiter(1).max_position(0), box_hi);
  EXPECT_DOUBLE_EQ(cycle.limiter(1).max_velocity(0), 0.5);
  rig.Cycle(cycle);
  const std::uint64_t id = cycle.Submit(Trigger::kHold);
  cycle.Run(rig.Next());
  ASSERT_TRUE(cycle.TakeDecision(id));
  ASSERT_EQ(rig.arm->commands_written(), 1u);
  // One cycle's step (0.5 rad/s for 1 ms) from where the arm was, towards the box.
  EXPECT_NEAR(rig.arm->last_command()[0], 1.49 - 0.0005, 1e-12);
  EXPECT_NEAR(rig.arm->last_command()[6], -1.499 + 0.0005, 1e-12);
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[1], 0.2) << "a joint inside the box holds where it is";
  double previous = rig.arm->last_command()[0];
  std::size_t written = rig.arm->commands_written();
  for (int i = 0; i < 200; ++i) {
    cycle.Run(rig.Next());
    if (rig.arm->commands_written() == written) break;  // arrived: no more writes
    written = rig.arm->commands_written();
    const double now = rig.arm->last_command()[0];
    EXPECT_LE(previous - now, 0.0005 + 1e-12);
    EXPECT_GE(now, box_hi - 1e-12);
    previous = now;
  }
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[0], box_hi);
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[6], -box_hi);
  const std::size_t arrived = rig.arm->commands_written();
  EXPECT_GT(arrived, 50u);
  for (int i = 0; i < 10; ++i) cycle.Run(rig.Next());
  EXPECT_EQ(rig.arm->commands_written(), arrived) << "held once arrived";
}

TEST(DaemonCycle, ShutdownCommandsTheSafeStateAtTheNextCycleThenSaysDone) {
  for (const auto action : {control::SafeStateAction::kHold, control::SafeStateAction::kIdle}) {
    Rig rig;
    for (hal::JointGroup* g : rig.groups) g->SetControlMode(hal::ControlMode::kDirect);
    rt::EventLog events;
    DaemonCycle cycle(rig.groups, Rig::Config(action), &events);
    for (int i = 0; i < 3; ++i) rig.Cycle(cycle);
    const std::size_t before = rig.arm->commands_written();
    cycle.RequestShutdown();
    EXPECT_TRUE(cycle.shutdown_requested());
    EXPECT_FALSE(cycle.shutdown_done());
    // A request after it is refused.
    const std::uint64_t id = cycle.Submit(Trigger::kHold);
    rig.Cycle(cycle);
    EXPECT_TRUE(cycle.shutdown_done());
    const hal::ControlMode expected = action == control::SafeStateAction::kHold
                                          ? hal::ControlMode::kPosition
                                          : hal::ControlMode::kIdle;
    for (hal::JointGroup* g : rig.groups) EXPECT_EQ(g->control_mode(), expected) << g->name();
    if (action == control::SafeStateAction::kHold) {
      EXPECT_EQ(rig.arm->commands_written(), before + 1);
      EXPECT_DOUBLE_EQ(rig.arm->last_command()[6], 0.7);
    }
    const std::optional<DecisionMessage> answer = cycle.TakeDecision(id);
    ASSERT_TRUE(answer);
    EXPECT_FALSE(answer->decision.accepted);
    EXPECT_STREQ(answer->decision.reason, "cubreachd is shutting down");
    EXPECT_TRUE(cycle.status().stopping);
    EXPECT_EQ(cycle.supervisor().num_transitions(), 0u) << "the supervisor was not asked";
    // The event says what was commanded and how many groups took it.
    const std::string log = DrainToText(events);
    EXPECT_NE(log.find(action == control::SafeStateAction::kHold
                           ? "the arm to its safe state (hold), taken by 2 of 2 joint groups"
                           : "the arm to its safe state (idle), taken by 2 of 2 joint groups"),
              std::string::npos)
        << log;
  }
}

TEST(DaemonCycle, RetunedTunablesAreTakenAtTheNextCycleAndKeepTheLatchedFault) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  rig.arm->InjectFault(0, hal::kFaultSilent);
  rig.Cycle(cycle);
  ASSERT_EQ(cycle.status().state, SupervisorState::kFault);
  rig.arm->ClearFaults();

  DaemonTunables tunables{Rig::Config(control::SafeStateAction::kIdle), {}};
  tunables.safety.overrun_streak = 7;
  tunables.limits.max_velocity_deg_s = 5.0;
  const std::uint64_t generation = cycle.Retune(tunables);
  EXPECT_EQ(generation, 1u);
  EXPECT_EQ(cycle.status().tunables_generation, 0u) << "not before the loop took it";
  EXPECT_EQ(cycle.monitor().config().overrun_streak, 3);
  const rt::CycleInfo next = rig.Next();
  cycle.Run(next);
  const DaemonStatus s = cycle.status();
  EXPECT_EQ(s.tunables_generation, 1u);
  EXPECT_EQ(s.tunables_cycle, next.cycle);
  EXPECT_EQ(s.tunables.safety.overrun_streak, 7);
  EXPECT_EQ(s.safe_state, control::SafeStateAction::kIdle);
  EXPECT_EQ(cycle.monitor().config().overrun_streak, 7);
  EXPECT_NEAR(cycle.limiter(1).max_velocity(0), 5.0 * M_PI / 180.0, 1e-12);
  EXPECT_EQ(s.state, SupervisorState::kFault) << "a reload acknowledges nothing";
  EXPECT_EQ(s.fault.cause, control::FaultCause::kJointFault);
  const nlohmann::json j = StatusToJson(s);
  EXPECT_EQ(j["tunables"]["generation"], 1);
  EXPECT_EQ(j["tunables"]["safety"]["overrun_streak"], 7);
  EXPECT_EQ(j["tunables"]["limits"]["max_velocity_deg_s"], 5.0);
  EXPECT_EQ(j["safe_state"], "idle");
}

TEST(DaemonCycle, AWiderMarginPullsAHoldAlreadyWrittenIntoTheNewBox) {
  Rig rig;
  rig.arm->SetPositions(std::vector<double>{1.4, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7});
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  const std::uint64_t id = cycle.Submit(Trigger::kHold);
  rig.Cycle(cycle);
  ASSERT_TRUE(cycle.TakeDecision(id));
  ASSERT_DOUBLE_EQ(rig.arm->last_command()[0], 1.4) << "inside the 3 deg box: held as measured";
  const std::size_t written = rig.arm->commands_written();
  DaemonTunables tunables{Rig::Config(control::SafeStateAction::kHold), {}};
  tunables.limits.position_margin_deg = 10.0;  // the box now ends at 1.5 - 0.1745 rad
  cycle.Retune(tunables);
  for (int i = 0; i < 200; ++i) rig.Cycle(cycle);
  EXPECT_GT(rig.arm->commands_written(), written);
  EXPECT_NEAR(rig.arm->last_command()[0], 1.5 - 10.0 * M_PI / 180.0, 1e-9);
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[1], 0.2);
}

TEST(DaemonCycle, RetuneRefusesLimitsAGroupCannotTakeAndHandsNothingOver) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  DaemonTunables tunables;
  tunables.limits.position_margin_deg = 89.0;  // the fake's joints span 172 deg
  EXPECT_THROW(cycle.Retune(tunables), std::invalid_argument);
  tunables = {};
  tunables.safety.overrun_streak = 0;
  EXPECT_THROW(cycle.Retune(tunables), std::invalid_argument);
  tunables = {};
  tunables.controller.servo.gain_end_per_s = 0.0;
  EXPECT_THROW(cycle.Retune(tunables), std::invalid_argument);
  EXPECT_THROW(cycle.Validate(tunables), std::invalid_argument);
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().tunables_generation, 0u);
  EXPECT_EQ(cycle.monitor().config().overrun_streak, 3);
}

// Runs the cycle every millisecond on a thread of its own, as the loop would, until destroyed
// (for requests through DaemonCycle::Handle, which wait for the loop's answer).
class CyclesInBackground {
 public:
  CyclesInBackground(Rig& rig, DaemonCycle& cycle)
      : thread_([&rig, &cycle, this] {
          while (!stop_) {
            rig.Cycle(cycle);
            std::this_thread::sleep_for(1ms);
          }
        }) {}
  ~CyclesInBackground() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// `trajectory`: the joints named go through the points at their times, each step within the
// limiter's speed (a leg too fast for it lags and arrives after the end), the others hold,
// and after the last point the group holds there; HOLD throughout.
// A DaemonCycle on its own clock (1 ms a cycle, from 0) that takes `trajectory` requests as
// the socket's thread hands them over.
struct TrajectoryBench {
  Rig rig;
  DaemonCycle cycle{rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr};
  std::int64_t t_ns{0};

  TrajectoryBench() { Run(); }
  void Run() {
    rt::CycleInfo info = rig.Next();
    info.deadline_ns = info.wake_ns = t_ns;
    cycle.Run(info);
    rig.robot.Step(1'000'000);
    t_ns += 1'000'000;
  }
  /// The last cycle's deadline.
  std::int64_t last_deadline_ns() const { return t_ns - 1'000'000; }
  /// Hands `request` over from another thread and cycles until it is answered and started;
  /// the reply, and in `decided_ns` the deadline of the cycle that started it.
  nlohmann::json Submit(const Request& request, std::int64_t* decided_ns) {
    nlohmann::json reply;
    std::atomic<bool> answered{false};
    std::thread socket([&] {
      reply = ReplyToJson(cycle.Handle(request, 5000ms));
      answered = true;
    });
    const std::uint64_t started = cycle.status().trajectories_started;
    *decided_ns = -1;
    while (!answered || *decided_ns < 0) {
      Run();
      if (*decided_ns < 0 && cycle.status().trajectories_started == started + 1) {
        *decided_ns = last_deadline_ns();
      }
      std::this_thread::sleep_for(100us);
    }
    socket.join();
    return reply;
  }
};

TEST(DaemonCycle, ATrajectoryTakesItsJointsThroughItsPointsWithinTheLimiterThenHolds) {
  TrajectoryBench bench;
  Rig& rig = bench.rig;
  DaemonCycle& cycle = bench.cycle;
  Request request;
  request.id = 4;
  request.command = Command::kTrajectory;
  request.joint_names = {"right_arm_2", "right_arm_0"};
  // Joint 2 from 0.3 to 0.5 in 0.5 s (0.4 rad/s), then to 0.1 in 0.5 s (0.8 rad/s: beyond the
  // limiter's 0.5 rad/s); joint 0 from 0.1 to 0.3, then 0.2.
  request.points = {{{0.5, 0.3}, {}, 0.5}, {{0.1, 0.2}, {0.0, 0.0}, 1.0}};
  // The cycle that decides starts it (its deadline is the trajectory's time 0).
  std::int64_t start_ns = -1;
  const nlohmann::json reply = bench.Submit(request, &start_ns);
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["result"]["state"], "HOLD");
  double previous2 = rig.arm->last_command()[2];
  double at_half0 = 0.0, at_end0 = 0.0;
  for (int i = 0; i < 2000; ++i) {
    bench.Run();
    const std::vector<double> command = rig.arm->last_command();
    const double t_s = static_cast<double>(bench.last_deadline_ns() - start_ns) * 1e-9;
    EXPECT_LE(std::abs(command[2] - previous2), 0.0005 + 1e-12) << "at " << t_s << " s";
    previous2 = command[2];
    EXPECT_DOUBLE_EQ(command[1], 0.2) << "a joint the trajectory does not name holds";
    if (std::abs(t_s - 0.5) < 1e-9) at_half0 = command[0];
    if (std::abs(t_s - 1.0) < 1e-9) at_end0 = command[0];
    if (std::abs(t_s - 0.25) < 1e-9) {
      EXPECT_NEAR(command[0], 0.2, 1e-9) << "half way to 0.3";
    }
  }
  EXPECT_NEAR(at_half0, 0.3, 1e-9);
  EXPECT_NEAR(at_end0, 0.2, 1e-9);
  EXPECT_NEAR(rig.arm->last_command()[2], 0.1, 1e-12) << "the lagging joint arrived after the end";
  const DaemonStatus status = cycle.status();
  EXPECT_EQ(status.state, SupervisorState::kHold);
  EXPECT_FALSE(status.trajectory_active);
  EXPECT_EQ(status.trajectories_started, 1u);
}

// A trajectory stamped later (start_in_s) holds its joints where they are until its time 0.
TEST(DaemonCycle, ATrajectoryStartingLaterHoldsItsJointsUntilThen) {
  TrajectoryBench bench;
  Request request;
  request.id = 5;
  request.command = Command::kTrajectory;
  request.joint_names = {"right_arm_0"};
  request.points = {{{0.3}, {}, 0.5}};
  request.start_in_s = 0.3;
  std::int64_t decided_ns = -1;
  const nlohmann::json reply = bench.Submit(request, &decided_ns);
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  const double from = bench.rig.arm->last_command()[0];
  for (int i = 0; i < 1000; ++i) {
    bench.Run();
    const double t_s = static_cast<double>(bench.last_deadline_ns() - decided_ns) * 1e-9;
    const double command = bench.rig.arm->last_command()[0];
    if (t_s <= 0.3 + 1e-9) {
      EXPECT_DOUBLE_EQ(command, from) << "before its start, at " << t_s << " s";
    }
    if (std::abs(t_s - 0.55) < 1e-9) {
      EXPECT_NEAR(command, from + (0.3 - from) * 0.5, 1e-9) << "half way at 0.25 s of its time";
    }
  }
  EXPECT_NEAR(bench.rig.arm->last_command()[0], 0.3, 1e-12);
}

// A trajectory the checks refuse changes nothing: the supervisor is not asked.
TEST(DaemonCycle, ATrajectoryOutsideTheLimitsOrMalformedIsRefusedAndNothingMoves) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  std::optional<CyclesInBackground> loop;
  loop.emplace(rig, cycle);
  Request request;
  request.command = Command::kTrajectory;
  request.joint_names = {"right_arm_0"};
  request.points = {{{1.49}, {}, 1.0}};  // beyond 1.5 rad less 3 deg
  nlohmann::json reply = ReplyToJson(cycle.Handle(request, 5000ms));
  EXPECT_EQ(reply["ok"], false);
  EXPECT_NE(reply["error"].get<std::string>().find(
                "trajectory refused: point 0: joint 'right_arm_0' at 1.4900 rad is outside its "
                "limits less the margin [-1.4476, 1.4476] rad"),
            std::string::npos)
      << reply.dump();
  request.joint_names = {"right_arm_0", "head_0"};
  request.points = {{{0.1, 0.1}, {}, 1.0}};
  reply = ReplyToJson(cycle.Handle(request, 5000ms));
  EXPECT_NE(reply["error"].get<std::string>().find("joints of two groups"), std::string::npos)
      << reply.dump();
  const std::size_t written = rig.arm->commands_written();
  loop.reset();
  EXPECT_EQ(cycle.status().state, SupervisorState::kIdle);
  EXPECT_EQ(cycle.status().trajectories_started, 0u);
  EXPECT_EQ(rig.arm->commands_written(), written);
}

TEST(DaemonCycle, AcceptedHoldSaysWhichGroupsRefusedThePosture) {
  Rig rig;
  rig.robot.fake_group("head")->Disable();  // not powered: commands are refused
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  std::optional<CyclesInBackground> loop;
  loop.emplace(rig, cycle);
  Request hold;
  hold.id = 9;
  hold.command = Command::kHold;
  const nlohmann::json reply = ReplyToJson(cycle.Handle(hold, 5000ms));
  loop.reset();
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["id"], 9);
  EXPECT_EQ(reply["result"]["state"], "HOLD");
  ASSERT_EQ(reply["result"]["posture_refused"].size(), 1u) << reply.dump();
  EXPECT_EQ(reply["result"]["posture_refused"][0]["group"], "head");
  EXPECT_EQ(reply["result"]["posture_refused"][0]["status"],
            std::string(hal::ToString(hal::Status::kNotEnabled)));
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition);
}

// A fake group whose first `busy` position writes find the bus busy, as the CAN backend's
// do while a non-real-time request holds the bus.
class BusyGroup final : public hal::JointGroup {
 public:
  BusyGroup(hal::fake::FakeJointGroup* inner, int busy) : inner_(inner), busy_(busy) {}
  const std::string& name() const override { return inner_->name(); }
  std::span<const std::string> joint_names() const override { return inner_->joint_names(); }
  std::span<const hal::JointLimits> limits() const override { return inner_->limits(); }
  bool SupportsMode(hal::ControlMode mode) const override { return inner_->SupportsMode(mode); }
  hal::Status Read(hal::JointState* state) override { return inner_->Read(state); }
  hal::Status WritePositions(std::span<const double> positions) override {
    if (busy_ > 0) {
      --busy_;
      return hal::Status::kBusy;
    }
    return inner_->WritePositions(positions);
  }
  hal::Status SetControlMode(hal::ControlMode mode) override {
    return inner_->SetControlMode(mode);
  }
  hal::ControlMode control_mode() const override { return inner_->control_mode(); }
  hal::Status Enable() override { return inner_->Enable(); }
  hal::Status Disable() override { return inner_->Disable(); }
  bool enabled() const override { return inner_->enabled(); }

 private:
  hal::fake::FakeJointGroup* inner_;
  int busy_;
};

TEST(DaemonCycle, AHoldTheBusRefusedIsSentAgainAtTheNextCycles) {
  Rig rig;
  BusyGroup busy(rig.arm, 2);
  DaemonCycle cycle({&busy}, Rig::Config(control::SafeStateAction::kHold), nullptr);
  rig.Cycle(cycle);
  rig.arm->InjectFault(1, hal::kFaultDevice);
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  EXPECT_EQ(cycle.status().groups[0].last_command, hal::Status::kBusy);
  const std::size_t written = rig.arm->commands_written();
  rig.Cycle(cycle);  // busy again
  EXPECT_EQ(rig.arm->commands_written(), written);
  rig.Cycle(cycle);  // taken: the positions of the cycle that faulted
  EXPECT_EQ(rig.arm->commands_written(), written + 1);
  EXPECT_EQ(cycle.status().groups[0].last_command, hal::Status::kOk);
  EXPECT_DOUBLE_EQ(rig.arm->last_command()[6], 0.7);
  rig.Cycle(cycle);
  EXPECT_EQ(rig.arm->commands_written(), written + 1) << "sent once it was taken";
}

TEST(DaemonCycle, AShutdownWaitsForABusyGroupThenSaysHowManyTookIt) {
  Rig rig;
  BusyGroup busy(rig.arm, 2);
  rt::EventLog events;
  DaemonCycle cycle({&busy}, Rig::Config(control::SafeStateAction::kHold), &events);
  rig.Cycle(cycle);
  const std::size_t written = rig.arm->commands_written();
  cycle.RequestShutdown();
  rig.Cycle(cycle);  // busy
  EXPECT_FALSE(cycle.shutdown_done());
  rig.Cycle(cycle);  // busy again
  EXPECT_FALSE(cycle.shutdown_done());
  rig.Cycle(cycle);  // taken
  EXPECT_TRUE(cycle.shutdown_done());
  EXPECT_EQ(rig.arm->commands_written(), written + 1);
  EXPECT_NE(DrainToText(events).find("taken by 1 of 1 joint groups"), std::string::npos);

  // A group that stays busy does not keep the daemon from stopping.
  Rig stuck_rig;
  BusyGroup stuck(stuck_rig.arm, 1'000'000);
  rt::EventLog stuck_events;
  DaemonCycle stuck_cycle({&stuck}, Rig::Config(control::SafeStateAction::kHold), &stuck_events);
  stuck_cycle.RequestShutdown();
  int cycles = 0;
  while (!stuck_cycle.shutdown_done() && cycles < 10 * kShutdownRetryCycles) {
    stuck_rig.Cycle(stuck_cycle);
    ++cycles;
  }
  EXPECT_TRUE(stuck_cycle.shutdown_done());
  EXPECT_EQ(cycles, kShutdownRetryCycles + 1);
  EXPECT_NE(DrainToText(stuck_events).find("taken by 0 of 1 joint groups"), std::string::npos);
}

TEST(DaemonCycle, ARequestTheClientGaveUpOnIsNotObeyedLater) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  const std::uint64_t late = cycle.Submit(Trigger::kHold, 1ms);
  const std::uint64_t in_time = cycle.Submit(Trigger::kIdle, 10s);
  std::this_thread::sleep_for(5ms);
  rt::CycleInfo info = rig.Next();
  info.wake_ns = rt::MonotonicNanos();
  cycle.Run(info);
  const std::optional<DecisionMessage> refused = cycle.TakeDecision(late);
  ASSERT_TRUE(refused);
  EXPECT_FALSE(refused->decision.accepted);
  EXPECT_STREQ(refused->decision.reason, "expired before the loop took it");
  EXPECT_EQ(cycle.status().state, SupervisorState::kIdle);
  EXPECT_EQ(cycle.status().num_transitions, 0u) << "the hold was not made";
  const std::optional<DecisionMessage> taken = cycle.TakeDecision(in_time);
  ASSERT_TRUE(taken);
  EXPECT_TRUE(taken->decision.accepted);
}

TEST(DaemonCycle, RequestsTimeOutWhenTheLoopDoesNotRun) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  Request idle;
  idle.command = Command::kIdle;
  const nlohmann::json reply = ReplyToJson(cycle.Handle(idle, 20ms));
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"], "the control loop did not answer");
}

std::filesystem::path SocketPath(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("cubreach-test-" + std::to_string(::getpid()) + "-" + name + ".sock");
}

nlohmann::json Ask(const std::filesystem::path& path, const std::string& line) {
  return nlohmann::json::parse(SendRequest(path, line, 5000));
}

// As cubreachd runs it: the loop on its own thread, the socket on another.
TEST(DaemonCycle, ThroughTheControlSocketAFaultedJointShowsInStatus) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  rt::Loop loop(rt::LoopConfig{0.001, rt::OverrunPolicy::kSkipMissed});
  // The fault is injected by the loop's thread (the fake is not thread-safe), when asked.
  std::atomic<bool> inject{false};
  std::atomic<bool> clear{false};
  std::thread rt_thread([&] {
    loop.Run([&](const rt::CycleInfo& info) {
      if (inject.exchange(false)) rig.arm->InjectFault(4, hal::kFaultSilent);
      if (clear.exchange(false)) rig.arm->ClearFaults();
      // The test runs on a shared machine: late cycles are not what it is about.
      rt::CycleInfo on_time = info;
      on_time.missed_periods = 0;
      cycle.Run(on_time);
      rig.robot.Step(info.period_ns);
    });
  });
  ControlSocketOptions options;
  options.path = SocketPath("daemon-cycle");
  ControlSocket socket(options,
                       [&](const Request& r) { return ReplyToJson(cycle.Handle(r, 2000ms)); });
  socket.Start();

  // Asks for the status until `done` says so (the loop runs at its own pace).
  auto wait_for = [&](auto done) {
    nlohmann::json status;
    for (int i = 0; i < 1000; ++i) {
      status = Ask(options.path, R"({"id":1,"command":"status"})");
      if (status["ok"] == true && done(status["result"])) break;
      std::this_thread::sleep_for(2ms);
    }
    return status;
  };
  nlohmann::json status = wait_for([](const nlohmann::json& r) { return r["running"] == true; });
  ASSERT_EQ(status["ok"], true) << status.dump();
  ASSERT_EQ(status["result"]["running"], true) << status.dump();
  EXPECT_EQ(status["result"]["state"], "IDLE");

  nlohmann::json reply = Ask(options.path, R"({"id":2,"command":"hold"})");
  EXPECT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["result"]["state"], "HOLD");
  reply = Ask(options.path, R"({"id":3,"command":"hold"})");
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"]["note"], "already holding");
  reply = Ask(options.path, R"({"id":4,"command":"babble"})");
  EXPECT_EQ(reply["ok"], false);
  EXPECT_NE(reply["error"].get<std::string>().find("'babble' needs the activities"),
            std::string::npos)
      << reply.dump();

  inject = true;
  status = wait_for([](const nlohmann::json& r) { return r["state"] == "FAULT"; });
  EXPECT_EQ(status["result"]["state"], "FAULT") << status.dump();
  EXPECT_EQ(status["result"]["fault"]["cause"], "joint fault");
  EXPECT_EQ(status["result"]["fault"]["description"], "right_arm joint 4: silent");
  EXPECT_EQ(status["result"]["transitions"][0]["from"], "HOLD");
  EXPECT_EQ(status["result"]["transitions"][0]["to"], "FAULT");

  reply = Ask(options.path, R"({"id":5,"command":"idle"})");
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"],
            "idle refused in FAULT: the fault persists (right_arm joint 4: silent)");

  clear = true;
  status = wait_for([](const nlohmann::json& r) { return r["groups"][1]["faults"] == "none"; });
  ASSERT_EQ(status["result"]["groups"][1]["faults"], "none") << status.dump();
  reply = Ask(options.path, R"({"id":6,"command":"idle"})");
  EXPECT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["result"]["state"], "IDLE");
  status = Ask(options.path, R"({"id":7,"command":"status"})");
  EXPECT_TRUE(status["result"]["fault"].is_null());
  EXPECT_EQ(status["result"]["last_fault"]["description"], "right_arm joint 4: silent");

  socket.Stop();
  loop.Stop();
  rt_thread.join();
}

// ----- the activities (babbling, training, tracking, reaching), as the cycle drives them

// An ActivityRunner the test scripts: it records what the cycle asked and returns the end,
// vision age and model output the test sets. Commands nothing itself.
class ScriptedActivities final : public ActivityRunner {
 public:
  void Enter(SupervisorState state, std::int64_t babble_poses) override {
    entered.push_back(state);
    last_babble_poses = babble_poses;
  }
  ActivityEnd Cycle(const rt::CycleInfo&, SupervisorState state,
                    const control::ControllerInputs& inputs,
                    control::ControllerCommands* commands) override {
    ++cycles;
    cycled_in = state;
    last_inputs = inputs;
    if (command) {
      commands->commanding = true;
      commands->start = std::exchange(start, false);
      commands->arm = arm_command;
      commands->head = head_command;
    }
    return std::exchange(end, ActivityEnd::kNone);
  }
  void Publish(const control::ControllerWrite& write) override {
    ++writes;
    last_write = write;
  }
  double vision_age_s() const override { return vision_age; }
  std::span<const double> model_output() const override { return output; }
  const control::ControllerStatus& controller_status() const override { return status; }
  bool has_model() const override { return model; }
  bool has_dataset() const override { return dataset; }
  bool SetReachTarget(const Request& request, std::string* error) override {
    if (!target_error.empty()) {
      *error = target_error;
      return false;
    }
    reach_target = request.target;
    reach_file = request.file;
    return true;
  }
  void Retune(const control::ControllerTunables& tunables) override {
    retuned.push_back(tunables);
  }

  std::vector<SupervisorState> entered;
  ReachTarget reach_target{ReachTarget::kBall};
  std::filesystem::path reach_file;
  std::string target_error;                          // when set, SetReachTarget refuses with it
  std::vector<control::ControllerTunables> retuned;  // every Retune, oldest first
  std::int64_t last_babble_poses{-1};
  int cycles{0};
  SupervisorState cycled_in{SupervisorState::kIdle};
  ActivityEnd end{ActivityEnd::kNone};
  double vision_age{0.01};
  std::vector<double> output;
  control::ControllerStatus status{};
  bool model{false};
  bool dataset{false};
  // When `command`: the controller's commands it gives (a start once, when `start`).
  bool command{false};
  bool start{false};
  std::array<double, 7> arm_command{};
  std::array<double, 6> head_command{};
  control::ControllerInputs last_inputs{};
  int writes{0};  // Publish calls
  control::ControllerWrite last_write{};
};

// Submits `trigger` and runs cycles until the loop decided it.
Decision DecideInline(Rig& rig, DaemonCycle& cycle, Trigger trigger, std::int64_t count = 0) {
  const std::uint64_t id = cycle.Submit(trigger, std::chrono::nanoseconds::max(), count);
  for (int i = 0; i < 5; ++i) {
    rig.Cycle(cycle);
    if (auto d = cycle.TakeDecision(id)) return d->decision;
  }
  ADD_FAILURE() << "no decision";
  return {};
}

TEST(DaemonActivities, BabbleTrainTrackAndReachRunTheActivityAndItsEndsMoveTheSupervisor) {
  Rig rig;
  ScriptedActivities activities;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachActivities(&activities);
  rig.Cycle(cycle);

  // Nothing to train on, nothing to reach with.
  Decision d = DecideInline(rig, cycle, Trigger::kTrain);
  EXPECT_FALSE(d.accepted);
  EXPECT_STREQ(d.reason, "no babbling dataset: babble first");
  d = DecideInline(rig, cycle, Trigger::kReach);
  EXPECT_FALSE(d.accepted);
  EXPECT_STREQ(d.reason, "no trained model: train first");
  EXPECT_EQ(activities.cycles, 0);

  // babble 40: the activity runs every cycle until it says it is done, then the arm holds.
  d = DecideInline(rig, cycle, Trigger::kBabble, 40);
  ASSERT_TRUE(d.accepted);
  EXPECT_EQ(cycle.status().state, SupervisorState::kBabbling);
  ASSERT_FALSE(activities.entered.empty());
  EXPECT_EQ(activities.entered.back(), SupervisorState::kBabbling);
  EXPECT_EQ(activities.last_babble_poses, 40);
  const int before = activities.cycles;
  for (int i = 0; i < 10; ++i) rig.Cycle(cycle);
  EXPECT_EQ(activities.cycles, before + 10);
  EXPECT_EQ(activities.cycled_in, SupervisorState::kBabbling);
  activities.dataset = true;
  activities.end = ActivityEnd::kBabblingDone;
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kHold);
  EXPECT_EQ(activities.entered.back(), SupervisorState::kHold) << "told the activity stopped";
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition) << "held by the daemon";
  const int after_babbling = activities.cycles;
  for (int i = 0; i < 5; ++i) rig.Cycle(cycle);
  EXPECT_EQ(activities.cycles, after_babbling) << "not cycled while holding";

  // train: the daemon holds the arm meanwhile; training done → READY (a model now).
  d = DecideInline(rig, cycle, Trigger::kTrain);
  ASSERT_TRUE(d.accepted) << d.reason;
  EXPECT_EQ(cycle.status().state, SupervisorState::kTraining);
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition);
  activities.model = true;
  activities.end = ActivityEnd::kTrainingDone;
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kReady);

  // track, then reach; a failed reach holds and says so in the status.
  d = DecideInline(rig, cycle, Trigger::kTrack);
  ASSERT_TRUE(d.accepted) << d.reason;
  EXPECT_EQ(activities.entered.back(), SupervisorState::kTracking);
  d = DecideInline(rig, cycle, Trigger::kReach);
  ASSERT_TRUE(d.accepted) << d.reason;
  EXPECT_EQ(activities.entered.back(), SupervisorState::kReaching);
  activities.end = ActivityEnd::kReachFailed;
  rig.Cycle(cycle);
  const DaemonStatus s = cycle.status();
  EXPECT_EQ(s.state, SupervisorState::kHold);
  EXPECT_EQ(s.last_reach, ActivityEnd::kReachFailed);
  const nlohmann::json j = StatusToJson(s);
  EXPECT_EQ(j["activity"]["last_reach"], "failed") << j.dump();
  EXPECT_EQ(j["transitions"][0]["cause"], "reach done");
}

// `reach pose FILE` hands the file to the activities before the supervisor is asked; a file
// they refuse is an error reply and the supervisor is not asked at all.
TEST(DaemonActivities, TheControllerTunablesOfAReloadReachTheActivitiesBetweenTwoCycles) {
  Rig rig;
  ScriptedActivities activities;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachActivities(&activities);
  rig.Cycle(cycle);
  DaemonTunables tunables;
  tunables.safety = Rig::Config(control::SafeStateAction::kHold);
  tunables.controller.servo.gain_start_per_s = 0.5;
  tunables.controller.servo.gain_end_per_s = 6.0;
  tunables.controller.gaze.gain_per_s = 2.5;
  tunables.controller.max_fit_rms_px = 0.8;
  tunables.limits.position_margin_deg = 10.0;
  tunables.limits.max_velocity_deg_s = 20.0;
  cycle.Validate(tunables);
  const std::uint64_t generation = cycle.Retune(tunables);
  EXPECT_TRUE(activities.retuned.empty()) << "handed over, not yet taken";
  rig.Cycle(cycle);
  ASSERT_EQ(activities.retuned.size(), 1u);
  // The set-point limits reach the one limiter of each group, which every command (the
  // activities' babbling, servo and gaze too) goes through.
  for (std::size_t g = 0; g < rig.groups.size(); ++g) {
    EXPECT_NEAR(cycle.limiter(g).max_velocity(0), 20.0 * M_PI / 180.0, 1e-12) << "group " << g;
  }
  EXPECT_EQ(activities.retuned[0].servo.gain_start_per_s, 0.5);
  EXPECT_EQ(activities.retuned[0].servo.gain_end_per_s, 6.0);
  EXPECT_EQ(activities.retuned[0].gaze.gain_per_s, 2.5);
  EXPECT_EQ(activities.retuned[0].max_fit_rms_px, 0.8);
  const nlohmann::json status = StatusToJson(cycle.status());
  EXPECT_EQ(status["tunables"]["generation"], generation);
  EXPECT_EQ(status["tunables"]["controller"]["servo"]["gain_end_per_s"], 6.0) << status.dump();
  EXPECT_EQ(status["tunables"]["controller"]["gaze"]["gain_per_s"], 2.5) << status.dump();
  EXPECT_EQ(status["tunables"]["controller"]["max_fit_rms_px"], 0.8) << status.dump();
  rig.Cycle(cycle);
  EXPECT_EQ(activities.retuned.size(), 1u) << "taken once";
}

TEST(DaemonActivities, ReachPoseGivesTheFileToTheActivitiesAndARefusedFileIsAnErrorReply) {
  Rig rig;
  ScriptedActivities activities;
  activities.model = true;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachActivities(&activities);
  std::optional<CyclesInBackground> loop;
  loop.emplace(rig, cycle);
  Request reach;
  reach.id = 4;
  reach.command = Command::kReach;
  reach.target = ReachTarget::kPose;
  reach.file = "/tmp/target.yaml";
  activities.target_error = "/tmp/target.yaml:3:7: left: needs 5 points [u, v]";
  const nlohmann::json refused = ReplyToJson(cycle.Handle(reach, 5000ms));
  const std::size_t entered_after_refusal = activities.entered.size();
  activities.target_error.clear();
  const nlohmann::json accepted = ReplyToJson(cycle.Handle(reach, 5000ms));
  loop.reset();
  EXPECT_EQ(refused["ok"], false) << refused.dump();
  EXPECT_EQ(refused["error"],
            "reach pose refused: /tmp/target.yaml:3:7: left: needs 5 points [u, v]");
  EXPECT_EQ(entered_after_refusal, 0u) << "the supervisor was asked for a refused target";
  ASSERT_EQ(accepted["ok"], true) << accepted.dump();
  EXPECT_EQ(accepted["result"]["state"], "REACHING");
  EXPECT_EQ(activities.reach_target, ReachTarget::kPose);
  EXPECT_EQ(activities.reach_file, "/tmp/target.yaml");
  ASSERT_FALSE(activities.entered.empty());
  EXPECT_EQ(activities.entered.back(), SupervisorState::kReaching);
}

TEST(DaemonActivities, StaleVisionWhileReachingFaultsAndStopsTheActivityInTheSameCycle) {
  Rig rig;
  ScriptedActivities activities;
  activities.model = true;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachActivities(&activities);
  rig.Cycle(cycle);
  ASSERT_TRUE(DecideInline(rig, cycle, Trigger::kReach).accepted);
  // Old frames do not matter while tracking, they do while reaching (max_vision_age_s 0.1).
  activities.vision_age = 0.5;
  const int cycles_before = activities.cycles;
  rig.Cycle(cycle);
  const DaemonStatus s = cycle.status();
  EXPECT_EQ(s.state, SupervisorState::kFault);
  EXPECT_EQ(s.fault.cause, control::FaultCause::kStaleVision);
  EXPECT_EQ(activities.entered.back(), SupervisorState::kFault);
  EXPECT_EQ(activities.cycles, cycles_before) << "the activity did not run in the fault's cycle";
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition) << "held: the safe state";
}

TEST(DaemonActivities, ANonFiniteModelOutputFaults) {
  Rig rig;
  ScriptedActivities activities;
  activities.model = true;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kIdle), nullptr);
  cycle.AttachActivities(&activities);
  ASSERT_TRUE(DecideInline(rig, cycle, Trigger::kHold).accepted);
  ASSERT_EQ(rig.arm->control_mode(), hal::ControlMode::kPosition);
  ASSERT_TRUE(DecideInline(rig, cycle, Trigger::kReach).accepted);
  activities.output.assign(20, 100.0);
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kReaching);
  activities.output[7] = std::numeric_limits<double>::quiet_NaN();
  rig.Cycle(cycle);
  EXPECT_EQ(cycle.status().state, SupervisorState::kFault);
  EXPECT_EQ(cycle.status().fault.cause, control::FaultCause::kModelOutput);
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kIdle) << "idle: the configured safe state";
}

// The activity's controller is a function of the cycle's inputs: it gets the joint states the
// cycle read, and its commands reach the arm and the head only through the cycle's one limiter
// per group, written once per cycle, and published back to it as limited.
TEST(DaemonActivities, TheControllersCommandsGoThroughTheCyclesOneLimiterPerGroup) {
  Rig rig;
  ScriptedActivities activities;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachActivities(&activities);
  rig.Cycle(cycle);
  std::size_t arm = rig.groups.size(), head = rig.groups.size();
  for (std::size_t g = 0; g < rig.groups.size(); ++g) {
    if (rig.groups[g]->name() == "right_arm") arm = g;
    if (rig.groups[g]->name() == "head") head = g;
  }
  ASSERT_LT(arm, rig.groups.size());
  ASSERT_LT(head, rig.groups.size());
  // Far beyond every joint's limits (the fake's are ±1.5 rad).
  activities.command = true;
  activities.start = true;
  activities.arm_command.fill(3.0);
  activities.head_command.fill(-3.0);
  ASSERT_TRUE(DecideInline(rig, cycle, Trigger::kBabble, 10).accepted);
  const control::SetpointLimiter& limiter = cycle.limiter(arm);
  std::vector<double> previous = rig.arm->last_command();
  for (int i = 0; i < 20; ++i) {
    const std::size_t written = rig.arm->commands_written();
    rig.Cycle(cycle);
    EXPECT_EQ(rig.arm->commands_written(), written + 1) << "the arm written once per cycle";
    EXPECT_EQ(activities.last_inputs.arm, &cycle.joint_states()[arm]) << "the cycle's read";
    EXPECT_EQ(activities.last_inputs.head, &cycle.joint_states()[head]);
    EXPECT_EQ(activities.last_inputs.arm_limiter, &limiter);
    const std::vector<double>& now = rig.arm->last_command();
    for (std::size_t j = 0; j < now.size(); ++j) {
      const int k = static_cast<int>(j);
      EXPECT_LE(now[j], limiter.max_position(k) + 1e-12) << "joint " << j;
      EXPECT_LE(now[j] - previous[j], limiter.max_velocity(k) * 1e-3 + 1e-12) << "joint " << j;
      EXPECT_EQ(now[j], limiter.last(k)) << "what the limiter let out";
      EXPECT_EQ(activities.last_write.arm[j], now[j]) << "published back as written";
    }
    previous = now;
  }
  EXPECT_EQ(rig.arm->control_mode(), hal::ControlMode::kDirect);
  EXPECT_EQ(activities.writes, activities.cycles) << "each cycle's write published back";
  EXPECT_EQ(activities.last_write.status, hal::Status::kOk);
  EXPECT_NE(activities.last_write.clamped_joints & 1u, 0u) << "the arm's clamp bits";
  EXPECT_NE(activities.last_write.clamped_joints & (1u << 8), 0u) << "the head's";
}

// Run is the whole cycle: it steps the robot after the write and calls the recorder after the
// step, and logs every change of the joints' fault flags.
class CountingObserver final : public CycleObserver {
 public:
  explicit CountingObserver(const hal::Robot* robot) : robot_(robot) {}
  void Observe(const rt::CycleInfo& info, const DaemonCycle&, std::int64_t work_end_ns,
               const control::TelemetryRecord*) override {
    ++calls;
    last_cycle = info.cycle;
    robot_ns = robot_->now_ns();
    last_work_end_ns = work_end_ns;
  }
  int calls{0};
  std::uint64_t last_cycle{0};
  std::int64_t robot_ns{0};
  std::int64_t last_work_end_ns{0};

 private:
  const hal::Robot* robot_;
};

TEST(DaemonCycle, OneRunStepsTheRobotThenFeedsTheRecorderAndLogsFaultFlags) {
  Rig rig;
  rt::EventLog events;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), &events);
  CountingObserver observer(&rig.robot);
  cycle.AttachRobot(&rig.robot);
  cycle.AttachObserver(&observer);
  const std::int64_t t0 = rig.robot.now_ns();
  const std::int64_t before = rt::MonotonicNanos();
  for (int i = 0; i < 3; ++i) cycle.Run(rig.Next());  // no Step of its own: the cycle steps
  EXPECT_EQ(rig.robot.now_ns(), t0 + 3'000'000);
  EXPECT_EQ(observer.calls, 3);
  EXPECT_EQ(observer.last_cycle, 2u);
  EXPECT_EQ(observer.robot_ns, t0 + 3'000'000) << "the recorder sees the cycle after its Step";
  EXPECT_GE(observer.last_work_end_ns, before);
  EXPECT_EQ(DrainToText(events).find("joint faults changed"), std::string::npos);
  rig.arm->InjectFault(2, hal::kFaultSilent);
  cycle.Run(rig.Next());
  EXPECT_NE(DrainToText(events).find("joint faults changed to silent at cycle 3"),
            std::string::npos);
}

// `status` shows each phase's time in the last complete cycle and the longest: none negative,
// together no longer than that cycle's work, which is no longer than the test saw Run take.
TEST(DaemonCycle, StatusShowsEachPhasesTimeOfTheLastCompleteCycle) {
  Rig rig;
  DaemonCycle cycle(rig.groups, Rig::Config(control::SafeStateAction::kHold), nullptr);
  cycle.AttachRobot(&rig.robot);
  EXPECT_FALSE(cycle.status().phases.valid);
  EXPECT_TRUE(StatusToJson(cycle.status())["phases"].is_null());
  std::int64_t longest_run_ns = 0, last_run_ns = 0;
  for (int i = 0; i < 20; ++i) {
    if (i == 5) (void)cycle.Submit(Trigger::kHold);
    const std::int64_t before = rt::MonotonicNanos();
    cycle.Run(rig.Next());
    last_run_ns = rt::MonotonicNanos() - before;
    if (i < 19) longest_run_ns = std::max(longest_run_ns, last_run_ns);
  }
  // Published in cycle 19: cycle 18's times.
  const DaemonStatus s = cycle.status();
  ASSERT_TRUE(s.phases.valid);
  EXPECT_EQ(s.cycle, 19u);
  EXPECT_EQ(s.phases.cycle, 18u);
  std::int64_t sum = 0;
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
    EXPECT_GE(s.phases.last_ns[p], 0) << ToString(static_cast<CyclePhase>(p));
    EXPECT_GE(s.phases.max_ns[p], s.phases.last_ns[p]) << ToString(static_cast<CyclePhase>(p));
    sum += s.phases.last_ns[p];
  }
  EXPECT_GT(sum, 0);
  EXPECT_LE(sum, s.phases.work_ns);
  EXPECT_LE(s.phases.work_ns, s.phases.work_max_ns);
  EXPECT_LE(s.phases.work_max_ns, longest_run_ns) << "within Run as the test timed it";
  const nlohmann::json j = StatusToJson(s)["phases"];
  EXPECT_EQ(j["cycle"], 18);
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
    const char* name = ToString(static_cast<CyclePhase>(p));
    ASSERT_TRUE(j["last_us"][name].is_number()) << name;
    EXPECT_DOUBLE_EQ(j["last_us"][name].get<double>(),
                     static_cast<double>(s.phases.last_ns[p]) * 1e-3)
        << name;
    EXPECT_DOUBLE_EQ(j["max_us"][name].get<double>(),
                     static_cast<double>(s.phases.max_ns[p]) * 1e-3)
        << name;
  }
  EXPECT_EQ(std::string(ToString(CyclePhase::kRead)), "read");
  EXPECT_EQ(std::string(ToString(CyclePhase::kTelemetry)), "telemetry");
}

}  // namespace
}  // namespace cubreach::daemon
