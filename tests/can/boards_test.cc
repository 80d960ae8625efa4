// The `can` backend against virtual iCub boards in front of fake joint groups, through a real
// kernel's vcan (run-in-uml.sh) and, for builds that cannot reach one (AddressSanitizer),
// through the in-process MemoryBus: `Vcan/...` and `Memory/...` run the same tests. `VcanTools`
// drives the boards with can-utils (cansend, candump, canplayer).

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/types.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "core/config_schema.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/icub_can/discovery.h"
#include "drivers/icub_can/virtual_board_server.h"
#include "drivers/socketcan/candump_log.h"
#include "drivers/socketcan/memory_bus.h"
#include "drivers/socketcan/raw_socket.h"
#include "hal/backend_registry.h"
#include "hal/fake/fake_robot.h"
#include "rt/clock.h"
#include "tests/can/rig.h"

namespace cubreach::icub_can {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

using namespace can_testing;  // the rig (rig.h)

class Boards : public ::testing::TestWithParam<Transport> {};

TEST_P(Boards, OpenSequenceConfiguresEveryBoard) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  ASSERT_EQ(robot.num_buses(), 2u);
  EXPECT_EQ(robot.joint_group_names(), (std::vector<std::string>{"right_arm", "head", "torso"}));
  hal::JointGroup* arm = robot.joint_group("right_arm");
  ASSERT_NE(arm, nullptr);
  ASSERT_EQ(arm->num_joints(), 7u);
  const hal::JointState s = ReadAll(arm);
  EXPECT_EQ(s.any_fault(), hal::kNoFault) << hal::DescribeFaults(s.any_fault());
  rig.boards().Stop();  // read the boards' state while they are still
  for (int address = 1; address <= 4; ++address) {
    const VirtualBoard* b = rig.boards().board(0, address);
    ASSERT_NE(b, nullptr);
    EXPECT_TRUE(b->protocol_acknowledged()) << address;
    EXPECT_EQ(b->broadcast_mask(), 0x15u) << "position | status | overflow";
    EXPECT_EQ(b->mode(0), mode::kIdle);
  }
  // Limits in ticks, ordered although the encoder factor is negative.
  const JointConfig& elbow = rig.buses()[0].groups.at("right_arm").joints[3];
  EXPECT_EQ(rig.boards().board(0, 2)->limits(1), LimitTicks(elbow));
}

// One trial of the test below: the RMS difference to the directly driven group [rad] and the
// transport delay that fits best [ms]; every joint must reach its set-point.
struct CanVsDirect {
  double rms{std::numeric_limits<double>::infinity()};
  int lag_ms{0};
};
CanVsDirect DriveThroughTheBoardsAndDirectly(Transport transport) {
  Rig rig(transport, ExampleBuses());
  hal::JointGroup* arm = rig.Host().joint_group("right_arm");
  EXPECT_EQ(arm->SetControlMode(hal::ControlMode::kDirect), hal::Status::kOk);
  EXPECT_EQ(arm->Enable(), hal::Status::kOk);
  const std::size_t n = arm->num_joints();
  // Powering up clips out-of-range joints into their limits (300 ms at least), and the boards
  // are heard without a fault.
  std::this_thread::sleep_for(300ms);
  hal::JointState start;
  EXPECT_TRUE(Eventually([&] { return (start = ReadAll(arm)).any_fault() == hal::kNoFault; }))
      << hal::DescribeFaults(start.any_fault());

  // Set-points: from where the arm is to the middle of each range, then a 0.5 Hz sine.
  std::vector<double> command(n);
  auto profile = [&](double t, std::size_t i) {
    const double c = Center(arm->limits()[i]);
    const double a = 0.15 * (arm->limits()[i].max_position - arm->limits()[i].min_position);
    const double blend = std::min(1.0, t / 0.5);
    return start.position[i] + blend * (c - start.position[i]) +
           (t > 0.5 ? a * std::sin(M_PI * (t - 0.5)) : 0);
  };
  struct Sample {
    double t;
    std::vector<double> command, measured;
  };
  std::vector<Sample> samples;
  Every(5ms, 2500ms, [&](double t) {
    for (std::size_t i = 0; i < n; ++i) command[i] = t < 2.0 ? profile(t, i) : profile(2.0, i);
    const hal::JointState s = ReadAll(arm);
    EXPECT_NE(arm->WritePositions(command), hal::Status::kInvalidArgument);
    samples.push_back({t, command, s.position});
  });
  const hal::JointState end = ReadAll(arm);
  EXPECT_EQ(end.any_fault(), hal::kNoFault) << hal::DescribeFaults(end.any_fault());

  // The same set-points given straight to a fake joint group of the same kind, in 1 ms steps.
  hal::fake::FakeRobot direct(WorldFor(rig.buses()));
  hal::fake::FakeJointGroup* g = direct.fake_group("right_arm");
  g->SetPositions(start.position);
  g->Enable();
  g->SetControlMode(hal::ControlMode::kDirect);
  std::vector<std::vector<double>> reference;  // [ms][joint]
  std::size_t k = 0;
  hal::JointState ds;
  ds.Resize(n);
  for (int ms = 0; ms <= 2500; ++ms) {
    while (k + 1 < samples.size() && samples[k + 1].t <= ms * 1e-3) ++k;
    g->WritePositions(samples[k].command);
    direct.Step(1'000'000);
    g->Read(&ds);
    reference.push_back(ds.position);
  }
  // The CAN path adds a transport delay (command period, board tick, the 5 ms broadcast period
  // and the next read); compare against the direct motion delayed by the delay that fits best.
  auto rms_at = [&](int lag_ms) {
    double sum = 0;
    int count = 0;
    for (const Sample& sample : samples) {
      const int ms = static_cast<int>(std::lround(sample.t * 1e3)) - lag_ms;
      if (sample.t < 0.3 || ms < 0 || ms >= static_cast<int>(reference.size())) continue;
      for (std::size_t i = 0; i < n; ++i) {
        const double d = sample.measured[i] - reference[ms][i];
        sum += d * d;
        ++count;
      }
    }
    return std::sqrt(sum / std::max(1, count));
  };
  int best_lag = 0;
  for (int lag = 0; lag <= 60; ++lag) {
    if (rms_at(lag) < rms_at(best_lag)) best_lag = lag;
  }
  const CanVsDirect result{rms_at(best_lag), best_lag};
  std::printf("CAN path vs direct: delay %d ms, RMS %.5f rad (%.5f rad without the delay)\n",
              best_lag, result.rms, rms_at(0));
  for (std::size_t i = 0; i < n; ++i) {
    const JointConfig& j = rig.buses()[0].groups.at("right_arm").joints[i];
    const double quantum = 1.0 / std::abs(j.encoder) * kRadPerDeg;
    EXPECT_NEAR(end.position[i], command[i], 0.002 + quantum)
        << "joint " << i << " reached its set-point";
    EXPECT_NEAR(end.position[i], reference.back()[i], 0.002 + quantum)
        << "joint " << i << " as driven directly";
  }
  return result;
}

TEST_P(Boards, DirectSetpointsGiveTheSameMotionAsDrivingTheJointGroupDirectly) {
  // 0.015 rad, under 4 % of the motion's 0.4 rad amplitude; 0.0004-0.0007 rad through vcan on a
  // quiet machine. A busy machine makes the emulated boards' rhythm slip (user-mode Linux on a
  // loaded host: 0.0151 rad once), so up to three trials are run, each checked for arrival,
  // and the best must be within the bound and the delay.
  constexpr double bound = 0.015;
  CanVsDirect best;
  for (int trial = 0; trial < 3 && !(best.rms < bound && best.lag_ms <= 40); ++trial) {
    const CanVsDirect t = DriveThroughTheBoardsAndDirectly(GetParam());
    if (HasFailure()) return;
    if (t.rms < best.rms) best = t;
  }
  EXPECT_LE(best.lag_ms, 40) << "transport delay of the CAN path [ms]";
  EXPECT_LT(best.rms, bound) << "RMS difference to the directly driven group, delayed by "
                             << best.lag_ms << " ms [rad]";
}

TEST_P(Boards, PositionMoveReachesTheTargetAndTheFirmwareClipsToTheLimits) {
  Rig rig(GetParam(), ExampleBuses());
  hal::JointGroup* arm = rig.Host().joint_group("right_arm");
  ASSERT_EQ(arm->SetControlMode(hal::ControlMode::kPosition), hal::Status::kOk);
  ASSERT_EQ(arm->Enable(), hal::Status::kOk);
  const std::size_t n = arm->num_joints();
  std::vector<double> speeds(n, 1.0);  // rad/s
  ASSERT_EQ(arm->SetReferenceVelocities(speeds), hal::Status::kOk);
  std::vector<double> target(n);
  for (std::size_t i = 0; i < n; ++i) target[i] = Center(arm->limits()[i]) + 0.1;
  target[3] = arm->limits()[3].max_position + 0.5;  // beyond the elbow's limit
  std::size_t moves = 0;
  Every(5ms, 2500ms, [&](double) {
    ReadAll(arm);  // a control cycle reads, then writes
    if (arm->WritePositions(target) == hal::Status::kOk) ++moves;
  });
  const hal::JointState s = ReadAll(arm);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(s.faults[i], hal::kNoFault) << i << ": " << hal::DescribeFaults(s.faults[i]);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double want = i == 3 ? arm->limits()[3].max_position : target[i];
    EXPECT_NEAR(s.position[i], want, 0.003) << "joint " << i;
  }
  EXPECT_GT(moves, 100u);
}

TEST_P(Boards, VelocityCommandsMoveAndStopWhenTheyStop) {
  Rig rig(GetParam(), ExampleBuses());
  hal::JointGroup* head = rig.Host().joint_group("head");
  ASSERT_EQ(head->SetControlMode(hal::ControlMode::kVelocity), hal::Status::kOk);
  ASSERT_EQ(head->Enable(), hal::Status::kOk);
  std::vector<double> v(head->num_joints(), 0.0);
  v[2] = 0.2;  // neck yaw, rad/s
  // 0.2 rad/s for 0.5 s moves the neck's yaw 0.1 rad, and nothing else. The boards integrate
  // on their own clock, which a busy machine can stall: up to three trials, each checked for
  // the direction and the other joints, the closest within 0.03 rad.
  double best_error = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 3 && best_error > 0.03; ++trial) {
    hal::JointState before;
    ASSERT_TRUE(Eventually([&] {
      before = ReadAll(head);
      return before.any_fault() == hal::kNoFault && std::abs(before.velocity[2]) < 1e-3;
    })) << "the head at rest, without a fault";
    hal::JointState moved;
    Every(5ms, 500ms, [&](double) {
      moved = ReadAll(head);
      head->WriteVelocities(v);
    });
    moved = ReadAll(head);
    const double travel = moved.position[2] - before.position[2];
    std::printf("trial %d: the neck's yaw moved %.4f rad at %.3f rad/s\n", trial, travel,
                moved.velocity[2]);
    EXPECT_GT(travel, 0.0) << "moved the other way";
    EXPECT_NEAR(moved.position[0], before.position[0], 0.002) << "another joint moved";
    if (std::abs(travel - 0.1) < best_error) {
      best_error = std::abs(travel - 0.1);
      EXPECT_NEAR(moved.velocity[2], 0.2, 0.05);
    }
    // No more VELOCITY_MOVE: the boards' velocity timeout (100 ms) stops the joint; after
    // 300 ms it stands still (two reads 50 ms apart agree).
    std::this_thread::sleep_for(300ms);
    EXPECT_TRUE(Eventually([&] {
      const hal::JointState a = ReadAll(head);
      std::this_thread::sleep_for(50ms);
      return std::abs(ReadAll(head).position[2] - a.position[2]) < 0.002;
    })) << "the joint did not stop when the commands stopped";
  }
  EXPECT_LE(best_error, 0.03) << "the neck's yaw travel differs from 0.1 rad by that much";
}

// Board 2 on vcan0 silenced once, timed on the kernel's receive stamps of its own frames (so
// that a busy machine, which delays the reads, cannot bend the result): how long after its
// last POSITION a read began that still found it heard, and how long after it the first read
// that found it silent ended. Detection is due at the first read after the window.
struct SilenceTiming {
  double last_heard_ms{0};  ///< the last read that found no fault began this long after it
  double detected_ms{0};    ///< the first read that found the fault ended this long after it
  hal::JointState state;    ///< what that read gave
};
SilenceTiming TimeASilence(Rig& rig, hal::JointGroup* arm) {
  SilenceTiming timing;
  timing.state.Resize(arm->num_joints());
  EXPECT_TRUE(Eventually([&] { return ReadAll(arm).any_fault() == hal::kNoFault; }))
      << "the board heard before its silence";
  const HostBus& host = rig.Host().host_bus(0);
  std::int64_t last_heard_read = 0;
  std::int64_t detected = 0;
  rig.boards().SilenceBoard("vcan0", 2, true);
  for (const std::int64_t give_up = rt::MonotonicNanos() + 2'000'000'000;
       detected == 0 && rt::MonotonicNanos() < give_up;) {
    const std::int64_t read_began = rt::MonotonicNanos();
    arm->Read(&timing.state);
    if ((timing.state.faults[2] & hal::kFaultSilent) != 0 &&
        (timing.state.faults[3] & hal::kFaultSilent) != 0) {
      detected = rt::MonotonicNanos();
    } else {
      last_heard_read = read_began;
      std::this_thread::sleep_for(500us);
    }
  }
  EXPECT_NE(detected, 0) << "board 2's joints never faulted";
  const std::int64_t last_position = host.board(2).last_position_ns;
  timing.last_heard_ms = static_cast<double>(last_heard_read - last_position) * 1e-6;
  timing.detected_ms = static_cast<double>(detected - last_position) * 1e-6;
  rig.boards().SilenceBoard("vcan0", 2, false);
  return timing;
}

TEST_P(Boards, ASilencedBoardIsDetectedWithinItsWindow) {
  std::vector<BusConfig> buses = ExampleBuses();
  for (BusConfig& bus : buses) bus.silence_periods = BusConfig{}.silence_periods;  // 3
  Rig rig(GetParam(), buses);
  hal::JointGroup* arm = rig.Host().joint_group("right_arm");
  const BusConfig& bus = rig.buses()[0];
  const double window_ms = bus.silence_periods * BroadcastPeriod(bus, 2) * 1e3;  // 15 ms
  const SilenceTiming t = TimeASilence(rig, arm);
  std::printf(
      "board 2 silent: last read as heard %.2f ms, detected %.2f ms after its last "
      "POSITION (window %.0f ms)\n",
      t.last_heard_ms, t.detected_ms, window_ms);
  EXPECT_GE(t.detected_ms, window_ms) << "detected before the window had passed";
  EXPECT_LE(t.last_heard_ms, window_ms) << "still read as heard after the window had passed";
  for (std::size_t j : {0u, 1u, 4u, 5u, 6u}) {
    EXPECT_EQ(t.state.faults[j] & hal::kFaultSilent, 0u) << "joint " << j << " is on another board";
  }
  EXPECT_EQ(t.state.faults[2], hal::kFaultSilent) << hal::DescribeFaults(t.state.faults[2]);
  EXPECT_TRUE(Eventually([&] { return ReadAll(arm).any_fault() == hal::kNoFault; }))
      << "the board talks again";
}

// cubreachd's start (CanRobot::WaitForBoards, before the loop's first cycle): a board that
// falls silent after the open sequence and speaks again later is waited for, so that the first
// cycle does not find it silent; one that never speaks again is named after the bound.
TEST_P(Boards, TheStartupWaitWaitsForABoardThatComesLate) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot robot(CanBackendOptions{rig.buses(), 30.0}, rig.HostFactory());
  hal::JointGroup* arm = robot.joint_group("right_arm");
  rig.boards().SilenceBoard("vcan0", 2, true);
  ASSERT_TRUE(Eventually([&] { return (ReadAll(arm).faults[2] & hal::kFaultSilent) != 0; }));
  // The board comes back while the wait runs (the wait's bound is far beyond it).
  std::thread late([&] {
    std::this_thread::sleep_for(100ms);
    rig.boards().SilenceBoard("vcan0", 2, false);
  });
  const BoardWait wait = robot.WaitForBoards();
  late.join();
  EXPECT_EQ(wait.silent, "") << "every board was heard";
  EXPECT_EQ(wait.boards, robot.num_boards());
  EXPECT_GT(wait.boards, 0u);
  EXPECT_GE(wait.waited_ns, 100'000'000) << "returned before the board spoke again";
  const hal::JointState state = ReadAll(arm);
  EXPECT_EQ(state.faults[2] & hal::kFaultSilent, 0u) << "the first read after the wait";
}

TEST_P(Boards, TheStartupWaitNamesABoardThatNeverSpeaks) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot robot(CanBackendOptions{rig.buses(), 0.2}, rig.HostFactory());
  hal::JointGroup* arm = robot.joint_group("right_arm");
  rig.boards().SilenceBoard("vcan0", 2, true);
  ASSERT_TRUE(Eventually([&] { return (ReadAll(arm).faults[2] & hal::kFaultSilent) != 0; }));
  const BoardWait wait = robot.WaitForBoards();
  EXPECT_EQ(wait.silent, "vcan0 board 2 (r_shoulder_yaw, r_elbow)");
  EXPECT_GE(wait.waited_ns, 200'000'000) << "gave up before its bound";
  rig.boards().SilenceBoard("vcan0", 2, false);
}

// The lifecycle (hal/lifecycle.h): a silent board puts its group in error, commands refused;
// once heard again the recovery configures it again (its gains and limits sent again, as the
// open sequence sent them) and the group is inactive, commands still refused, until Activate,
// which sends the mode again with the set-points at the measured positions.
TEST_P(Boards, ARestoredBoardIsConfiguredAgainAndRejoinsOnlyWhenActivated) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  hal::JointGroup* arm = robot.joint_group("right_arm");
  ASSERT_EQ(arm->SetControlMode(hal::ControlMode::kPosition), hal::Status::kOk);
  ASSERT_EQ(arm->Enable(), hal::Status::kOk);
  EXPECT_EQ(arm->lifecycle(), hal::Lifecycle::kActive);
  hal::JointState s;
  ASSERT_TRUE(Eventually([&] { return (s = ReadAll(arm)).any_fault() == hal::kNoFault; }));
  EXPECT_EQ(arm->WritePositions(s.position), hal::Status::kOk);

  rig.boards().SilenceBoard("vcan0", 2, true);
  ASSERT_TRUE(Eventually([&] {
    s = ReadAll(arm);
    return arm->lifecycle() == hal::Lifecycle::kError;
  }));
  EXPECT_NE(s.faults[2] & hal::kFaultSilent, 0u);
  EXPECT_EQ(arm->WritePositions(s.position), hal::Status::kFault);
  EXPECT_EQ(arm->SetControlMode(hal::ControlMode::kDirect), hal::Status::kFault);
  auto tap = rig.Tap("vcan0");  // from the silence on: what the recovery sends
  rig.boards().SilenceBoard("vcan0", 2, false);
  ASSERT_TRUE(Eventually([&] {
    s = ReadAll(arm);
    return arm->lifecycle() != hal::Lifecycle::kError;
  })) << hal::DescribeFaults(s.any_fault());
  EXPECT_EQ(s.any_fault(), hal::kNoFault) << hal::DescribeFaults(s.any_fault());
  EXPECT_EQ(robot.boards_restored(), 1u);
  // Never back to active by itself, over a hundred reads.
  for (int i = 0; i < 100; ++i) {
    s = ReadAll(arm);
    ASSERT_EQ(arm->lifecycle(), hal::Lifecycle::kInactive) << "read " << i;
    ASSERT_EQ(arm->WritePositions(s.position), hal::Status::kNotEnabled) << "read " << i;
    std::this_thread::sleep_for(1ms);
  }
  // Board 2's two joints got their gains and limits again, and nothing went to the others.
  const auto& joints = rig.buses()[0].groups.at("right_arm").joints;
  std::map<int, int> min_limit, max_limit, p_gain;  // by axis of board 2
  for (const Message& m : DrainMessages(*tap)) {
    if (const auto* c = std::get_if<SetMinPosition>(&m)) {
      ASSERT_EQ(c->to.board, 2);
      ++min_limit[c->to.axis];
      EXPECT_EQ(c->value, LimitTicks(joints[2 + c->to.axis]).first);
    } else if (const auto* x = std::get_if<SetMaxPosition>(&m)) {
      ASSERT_EQ(x->to.board, 2);
      ++max_limit[x->to.axis];
      EXPECT_EQ(x->value, LimitTicks(joints[2 + x->to.axis]).second);
    } else if (const auto* g = std::get_if<SetPGain>(&m)) {
      ASSERT_EQ(g->to.board, 2);
      ++p_gain[g->to.axis];
      EXPECT_EQ(g->value, joints[2 + g->to.axis].pid.kp);
    }
  }
  EXPECT_EQ(min_limit, (std::map<int, int>{{0, 1}, {1, 1}}));
  EXPECT_EQ(max_limit, (std::map<int, int>{{0, 1}, {1, 1}}));
  EXPECT_EQ(p_gain, (std::map<int, int>{{0, 1}, {1, 1}}));

  ASSERT_EQ(arm->Activate(), hal::Status::kOk);
  EXPECT_EQ(arm->lifecycle(), hal::Lifecycle::kActive);
  // The mode went out again to every joint.
  int mode_frames = 0;
  for (const Message& m : DrainMessages(*tap)) {
    if (const auto* c = std::get_if<icub_can::SetControlMode>(&m)) {
      EXPECT_EQ(c->mode, mode::kPosition);
      ++mode_frames;
    }
  }
  EXPECT_EQ(mode_frames, static_cast<int>(arm->num_joints()));
  s = ReadAll(arm);
  EXPECT_EQ(arm->WritePositions(s.position), hal::Status::kOk);
}

// A read after a pause finds the backlog, in which the boards look silent (the kernel keeps a
// full socket's oldest frames; the MemoryBus gives them oldest first, more than one read takes).
// That is no loss: the group stays active and no board is configured again.
TEST_P(Boards, TheBacklogAfterAPauseLosesNoBoard) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  hal::JointGroup* arm = robot.joint_group("right_arm");
  ASSERT_EQ(arm->Enable(), hal::Status::kOk);
  hal::JointState s;
  ASSERT_TRUE(Eventually([&] { return (s = ReadAll(arm)).any_fault() == hal::kNoFault; }));
  std::this_thread::sleep_for(1s);  // not read meanwhile: the backlog builds up
  s = ReadAll(arm);
  ASSERT_NE(s.any_fault() & hal::kFaultSilent, 0u) << "the first read finds old frames only";
  ASSERT_TRUE(Eventually([&] { return (s = ReadAll(arm)).any_fault() == hal::kNoFault; }))
      << hal::DescribeFaults(s.any_fault());
  EXPECT_EQ(arm->lifecycle(), hal::Lifecycle::kActive);
  EXPECT_EQ(robot.boards_restored(), 0u);
}

// The check above against a slowed detection (a window of 12 periods, 60 ms, where 15 ms is
// claimed): it must be rejected. A read lands in the 45 ms between the claimed window and the
// slowed one unless the machine stalls the reader for all of it, so one of three silences is
// enough.
TEST_P(Boards, ASlowedSilenceDetectionFailsTheCheck) {
  std::vector<BusConfig> buses = ExampleBuses();
  const double claimed_ms = BusConfig{}.silence_periods * BroadcastPeriod(buses[0], 2) * 1e3;
  for (BusConfig& bus : buses) bus.silence_periods = 12;
  Rig rig(GetParam(), buses);
  hal::JointGroup* arm = rig.Host().joint_group("right_arm");
  bool rejected = false;
  for (int trial = 0; trial < 3 && !rejected; ++trial) {
    const SilenceTiming t = TimeASilence(rig, arm);
    std::printf(
        "slowed detection: last read as heard %.2f ms, detected %.2f ms after the last "
        "POSITION (claimed window %.0f ms)\n",
        t.last_heard_ms, t.detected_ms, claimed_ms);
    rejected = t.last_heard_ms > claimed_ms;
  }
  EXPECT_TRUE(rejected) << "a detection at 60 ms passed the check of a 15 ms window";
}

TEST_P(Boards, CorruptFramesAreCountedAndDropped) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  hal::JointGroup* arm = robot.joint_group("right_arm");
  HostBus& host = robot.host_bus(0);
  const std::uint64_t malformed_before = host.stats().malformed;
  const hal::JointState truth = ReadAll(arm);
  rig.boards().SetCorruptShare(0.3);
  double worst = 0;
  Every(2ms, 600ms, [&](double) {
    ReadAll(robot.joint_group("head"));
    const hal::JointState s = ReadAll(arm);
    for (std::size_t i = 0; i < s.position.size(); ++i) {
      worst = std::max(worst, std::abs(s.position[i] - truth.position[i]));
    }
  });
  rig.boards().SetCorruptShare(0.0);
  // The damaged frames still on the buses are read and counted.
  const std::uint64_t corrupted = rig.boards().stats().corrupted;
  std::uint64_t malformed = 0;
  Eventually([&] {
    ReadAll(arm);
    ReadAll(robot.joint_group("head"));
    malformed = host.stats().malformed + robot.host_bus(1).stats().malformed - malformed_before;
    return malformed >= corrupted;
  });
  EXPECT_GT(corrupted, 100u);
  EXPECT_EQ(malformed, corrupted) << "every damaged frame was recognised and dropped";
  EXPECT_LT(worst, 1e-9) << "no damaged value reached the joint state";
}

TEST_P(Boards, LatencyDelaysEveryBoardFrameAndDropsAreLost) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  HostBus& host = robot.host_bus(0);
  const JointConfig& joint = *host.joints()[0];
  const Frame request = Encode(GetEncoderPosition{{1, 0}});
  auto round_trip = [&] {
    const auto t0 = Clock::now();
    const auto reply = host.Request(request, 0.5);
    EXPECT_TRUE(reply.has_value());
    if (reply) {
      EXPECT_TRUE(std::holds_alternative<EncoderPositionReply>(*reply));
    }
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  // Without latency, the quickest of three round trips is under 40 ms (a busy machine may
  // delay any one); with 40 ms of latency, none is quicker than that.
  const double fast = std::min({round_trip(), round_trip(), round_trip()});
  rig.boards().SetLatency(0.040);
  const double slow = round_trip();
  rig.boards().SetLatency(0.0);
  EXPECT_GE(slow, 40.0);
  EXPECT_LT(fast, 40.0);
  EXPECT_EQ(host.axis(joint).mode, mode::kIdle);
  // Dropping: what the boards lose never arrives.
  std::this_thread::sleep_for(60ms);  // the delayed frames are out
  auto tap = rig.Tap("vcan0");
  rig.boards().SetDropShare(0.5);
  const auto before = rig.boards().stats();
  std::this_thread::sleep_for(400ms);
  rig.boards().SetDropShare(0.0);
  const auto after = rig.boards().stats();
  std::array<Frame, 64> batch;
  std::size_t received = 0;
  while (std::size_t k = tap->Receive(batch)) received += k;
  const double dropped = static_cast<double>(after.dropped - before.dropped);
  const double sent = static_cast<double>(after.frames_out - before.frames_out);
  EXPECT_NEAR(dropped / (dropped + sent), 0.5, 0.08);
  EXPECT_GT(received, 0u);
}

TEST_P(Boards, StatusFaultFlagsAndBusOffFaultTheJoints) {
  Rig rig(GetParam(), ExampleBuses());
  CanRobot& robot = rig.Host();
  hal::JointGroup* arm = robot.joint_group("right_arm");
  hal::JointGroup* head = robot.joint_group("head");
  rig.boards().SetFaultFlags("vcan0", 3, 1, axis_fault::kOverCurrent);
  hal::JointState s;
  EXPECT_TRUE(Eventually([&] { return (s = ReadAll(arm)).faults[5] != hal::kNoFault; }));
  EXPECT_EQ(s.faults[5], hal::kFaultDevice) << hal::DescribeFaults(s.faults[5]);
  EXPECT_EQ(s.faults[4], hal::kNoFault);
  EXPECT_EQ(robot.can_group("right_arm")->board_mode(5), mode::kHwFault);
  hal::JointState hs = ReadAll(head);
  EXPECT_EQ(hs.any_fault(), hal::kNoFault);
  // A bus-off on the head's bus (as the host's controller would report it).
  rig.boards().InjectBusOff("vcan1");
  EXPECT_TRUE(Eventually([&] {
    hs = ReadAll(head);
    return std::all_of(hs.faults.begin(), hs.faults.end(),
                       [](hal::FaultMask f) { return (f & hal::kFaultBusOff) != 0; });
  })) << "every head joint faults with the bus-off";
  EXPECT_EQ(ReadAll(arm).faults[0], hal::kNoFault) << "the arm's bus is fine";
  EXPECT_EQ(robot.host_bus(1).bus_state().controller, socketcan::ControllerState::kBusOff);
  rig.boards().InjectRestart("vcan1");
  EXPECT_TRUE(Eventually([&] { return ReadAll(head).any_fault() == hal::kNoFault; }));
  // A board reporting bus-off in its own STATUS CAN byte.
  rig.boards().SetCanStatus("vcan1", 5, can_status::kBusOff);
  hal::JointState ts;
  EXPECT_TRUE(Eventually(
      [&] { return (ts = ReadAll(robot.joint_group("torso"))).faults[0] != hal::kNoFault; }));
  EXPECT_EQ(ts.faults[0], hal::kFaultBusOff);
  EXPECT_EQ(ts.faults[1], hal::kNoFault);
}

TEST_P(Boards, RecordedTrafficReplaysTheSameMotion) {
  const auto log = std::filesystem::temp_directory_path() /
                   (std::string("cubreach_record_") +
                    (GetParam() == Transport::kVcan ? "vcan" : "mem") + ".log");
  std::filesystem::remove(log);
  std::vector<BusConfig> buses = ExampleBuses();
  buses.resize(1);
  buses[0].record = log.string();
  std::vector<std::pair<double, double>> recorded;  // (t, joint 0)
  {
    Rig rig(GetParam(), buses);
    hal::JointGroup* arm = rig.Host().joint_group("right_arm");
    arm->SetControlMode(hal::ControlMode::kDirect);
    ASSERT_EQ(arm->Enable(), hal::Status::kOk);
    std::vector<double> command(arm->num_joints());
    const hal::JointState start = ReadAll(arm);
    Every(5ms, 800ms, [&](double t) {
      for (std::size_t i = 0; i < command.size(); ++i) command[i] = start.position[i] - 0.3 * t;
      arm->WritePositions(command);
      recorded.emplace_back(t, ReadAll(arm).position[0]);
    });
    rig.ResetHost();  // closes the log
  }
  ASSERT_TRUE(std::filesystem::exists(log)) << "the log is renamed into place when closed";
  EXPECT_FALSE(std::filesystem::exists(log.string() + ".part"));
  const auto frames = socketcan::ReadCandumpLog(log);
  std::size_t commands = 0, positions = 0;
  for (const auto& f : frames) {
    EXPECT_EQ(f.iface, "vcan0");
    const Decoded d = Decode(f.frame);
    commands += std::holds_alternative<SetCommandPosition>(d.message);
    positions += std::holds_alternative<PositionBroadcast>(d.message);
  }
  EXPECT_GT(commands, 7u * 50);  // 160 cycles, fewer when a slow machine bunches them
  EXPECT_GT(positions, 4u * 100);

  // The replay backend plays it back: the joint passes the same positions at the same times.
  hal::BackendSelection sel;
  sel.backend = "replay";
  YAML::Node bus_node = YAML::Load(config::ToYaml(buses[0]));
  bus_node["record"] = "";
  sel.options.node["log"] = log.string();
  sel.options.node["buses"].push_back(bus_node);
  RegisterBackends();
  std::unique_ptr<hal::Robot> replay = hal::Robots().Create(sel);
  EXPECT_EQ(replay->backend(), "replay");
  hal::JointGroup* arm = replay->joint_group("right_arm");
  // Align on the first recorded motion: the replay starts at the log's first frame.
  std::vector<std::pair<double, double>> replayed;
  Every(5ms, 1500ms, [&](double t) { replayed.emplace_back(t, ReadAll(arm).position[0]); });
  const double low = std::min_element(recorded.begin(), recorded.end(), [](auto& a, auto& b) {
                       return a.second < b.second;
                     })->second;
  const double lowest_replayed =
      std::min_element(replayed.begin(), replayed.end(), [](auto& a, auto& b) {
        return a.second < b.second;
      })->second;
  EXPECT_NEAR(lowest_replayed, low, 0.003) << "the replay reaches the same end of the motion";
  EXPECT_LT(replayed.back().second, replayed[replayed.size() / 8].second - 0.1) << "and moves";
  std::filesystem::remove(log);
}

TEST_P(Boards, DiscoveryFindsEveryBoardAndStopsThem) {
  Rig rig(GetParam(), ExampleBuses());
  auto tap = rig.Tap("vcan1");
  const std::vector<BootloaderReply> found = Discover(tap.get(), 0.1);
  ASSERT_EQ(found.size(), 5u);
  const int expected[] = {1, 2, 3, 5, 6};
  for (std::size_t i = 0; i < found.size(); ++i) {
    EXPECT_EQ(found[i].from, expected[i]);
    EXPECT_EQ(found[i].board_type, kBoardType4dc);
  }
  // Once the frames already sent are read, the buses stay quiet (30 ms: six broadcast periods).
  std::array<Frame, 64> batch;
  EXPECT_TRUE(Eventually([&] {
    while (tap->Receive(batch) > 0) {
    }
    std::this_thread::sleep_for(30ms);
    return tap->Receive(batch) == 0;
  })) << "the MC4 clears its broadcast masks on the bootloader broadcast";
}

TEST_P(Boards, OpenExplainsWhatIsMissing) {
  {
    Rig rig(GetParam(), ExampleBuses(), {}, /*start_boards=*/false);
    try {
      rig.Host();
      FAIL() << "opened a bus without boards";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("board 1 (axis 0, joint r_shoulder_pitch) did not answer "
                          "GET_FIRMWARE_VERSION within 300 ms"),
                std::string::npos)
          << what;
      EXPECT_NE(what.find("cubreach can serve-boards --iface vcan0"), std::string::npos) << what;
    }
  }
  BoardServerOptions old;
  old.identity.protocol_minor = 5;
  Rig rig(GetParam(), ExampleBuses(), old);
  try {
    rig.Host();
    FAIL() << "accepted boards with protocol 1.5";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("speaks CAN protocol 1.5 and did not acknowledge ours; "
                                         "cubreach needs 1.6"),
              std::string::npos)
        << e.what();
  }
  std::vector<BusConfig> busy = ExampleBuses();
  busy[0].command_period_s = 0.001;
  Rig loaded(GetParam(), busy);
  EXPECT_THROW(loaded.Host(), std::invalid_argument) << "over the bus-load budget";
}

INSTANTIATE_TEST_SUITE_P(Vcan, Boards, ::testing::Values(Transport::kVcan));
INSTANTIATE_TEST_SUITE_P(Memory, Boards, ::testing::Values(Transport::kMemory));

// ---- can-utils against the virtual boards (vcan only). --------------------------------------

std::string Run(const std::string& command) {
  std::string out;
  if (FILE* p = popen(command.c_str(), "r")) {
    char buf[4096];
    while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
    pclose(p);
  }
  return out;
}

/// Starts `command` in the background with its output in `output`; returns its pid.
pid_t Background(const std::string& command, const std::filesystem::path& output) {
  const std::string pid = Run(fmt::format("{} > {} 2>&1 & echo $!", command, output.string()));
  return static_cast<pid_t>(std::stol(pid));
}

/// Waits until the process `pid` has exited (a background candump has flushed its log). It is
/// not our child (the shell that started it has gone), so a zombie counts as exited.
bool WaitForExit(pid_t pid, std::chrono::milliseconds timeout) {
  return Eventually(
      [pid] {
        std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
        std::string pid_field, name, state;
        return !(stat >> pid_field >> name >> state) || state == "Z";
      },
      timeout);
}

/// Waits until `path` contains `needle` (a background candump is really listening).
bool WaitForText(const std::filesystem::path& path, const std::string& needle,
                 std::chrono::milliseconds timeout, const std::function<void()>& poke = {}) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (poke) poke();
    std::ifstream in(path);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.find(needle) != std::string::npos) return true;
    std::this_thread::sleep_for(50ms);
  }
  return false;
}

std::string Le32(std::int32_t v) {
  return fmt::format("{:02X}{:02X}{:02X}{:02X}", v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF,
                     (v >> 24) & 0xFF);
}

TEST(VcanTools, CansendDrivesBoardOneAndCandumpShowsPositionsConvergingToTheTarget) {
  std::vector<BusConfig> buses = ExampleBuses();
  buses.resize(1);
  hal::fake::FakeRobot world(WorldFor(buses));
  BoardServer server(buses, &world, OpenBoardSocket);
  server.Start();
  const auto dump = std::filesystem::temp_directory_path() / "cubreach_candump_positions.log";
  const auto setup = std::filesystem::temp_directory_path() / "cubreach_setup.log";
  // The set-up the host's open sequence would do, played by canplayer in one go (a process
  // start costs about a second under user-mode Linux): broadcast policy, the seven PID gains
  // the firmware wants before it powers up, and the protocol handshake.
  {
    std::ofstream out(setup);
    for (const char* frame : {
             "001#4905000000",  // SET_BCAST_POLICY position | status
             "001#1E007D",      // SET_P_GAIN 32000
             "001#203200",      // SET_D_GAIN 50
             "001#220000",      // SET_I_GAIN 0
             "001#243505",      // SET_ILIM_GAIN 1333
             "001#260000",      // SET_OFFSET 0
             "001#280D00",      // SET_SCALE 13
             "001#2A3505",      // SET_TLIM 1333
             "001#5B0106",      // GET_FIRMWARE_VERSION, host protocol 1.6
         }) {
      out << "(0.000000) vcan0 " << frame << "\n";
    }
  }
  ASSERT_EQ(std::system(fmt::format("canplayer -t -I {}", setup.string()).c_str()), 0);
  // candump: POSITION broadcasts of board 1 only (id 0x111).
  const pid_t candump = Background("timeout 60 candump -L vcan0,111:7FF", dump);
  ASSERT_TRUE(WaitForText(dump, "vcan0 111#", 20s)) << "candump did not start";
  const std::int32_t target = 2500;  // ticks: about -40 deg on the shoulder pitch
  ASSERT_EQ(std::system("cansend vcan0 001#0901"), 0);  // SET_CONTROL_MODE position
  // POSITION_MOVE to 2500 ticks at speed 100 (x 10 ticks/s: 1000 ticks/s, about 0.45 s).
  ASSERT_EQ(std::system(("cansend vcan0 001#1B" + Le32(target) + "6400").c_str()), 0);
  // Until a POSITION at the target (or close to it: checked below) has been dumped, and 0.1 s
  // more of them.
  WaitForText(dump, "111#" + Le32(target), 10s);
  std::this_thread::sleep_for(100ms);
  kill(candump, SIGINT);  // timeout passes it on to candump, which flushes and exits
  EXPECT_TRUE(WaitForExit(candump, 5s)) << "candump did not exit on SIGINT";
  server.Stop();
  const VirtualBoard* board = server.board(0, 1);
  ASSERT_NE(board, nullptr);
  EXPECT_EQ(board->mode(0), mode::kPosition);
  const auto frames = socketcan::ReadCandumpLog(dump);
  std::vector<std::int32_t> axis0;
  for (const auto& f : frames) {
    ASSERT_EQ(f.frame.id, 0x111u);
    axis0.push_back(std::get<PositionBroadcast>(Decode(f.frame).message).position_ticks[0]);
  }
  ASSERT_GT(axis0.size(), 80u) << "a POSITION every 5 ms, for the 0.45 s move and more";
  const std::int32_t first = axis0.front();
  EXPECT_GT(std::abs(first - target), 300) << "the joint started away from the target";
  EXPECT_NEAR(axis0.back(), target, 2);
  // Converging: the distance to the target never grows by more than a tick.
  for (std::size_t i = 1; i < axis0.size(); ++i) {
    ASSERT_LE(std::abs(axis0[i] - target), std::abs(axis0[i - 1] - target) + 1) << i;
  }
  std::filesystem::remove(dump);
  std::filesystem::remove(setup);
}

TEST(VcanTools, CanplayerPlaysOurRecordingAndCandumpReadsIt) {
  const auto log = std::filesystem::temp_directory_path() / "cubreach_record_tools.log";
  std::vector<BusConfig> buses = ExampleBuses();
  buses.resize(1);
  buses[0].record = log.string();
  {
    hal::fake::FakeRobot world(WorldFor(buses));
    BoardServer server(buses, &world, OpenBoardSocket);
    server.Start();
    CanRobot robot(CanBackendOptions{buses});
    std::this_thread::sleep_for(300ms);
    server.Stop();
  }
  const auto ours = socketcan::ReadCandumpLog(log);
  ASSERT_GT(ours.size(), 100u);
  // canplayer sends the log's vcan0 lines on vcan1; candump -L records them. Marker frames
  // (0x7FE, 0x7FD) from our own socket tell when candump listens and when it has seen all.
  const auto theirs_file =
      std::filesystem::temp_directory_path() / "cubreach_record_tools_dump.log";
  const pid_t candump = Background("timeout 60 candump -L vcan1", theirs_file);
  socketcan::SocketOptions o;
  o.interface = "vcan1";
  socketcan::RawSocket marker(o);
  Frame begin;
  begin.id = 0x7FE;
  ASSERT_TRUE(WaitForText(theirs_file, "7FE#", 20s, [&] { marker.Send(begin); }));
  ASSERT_EQ(std::system(fmt::format("canplayer -I {} vcan1=vcan0", log.string()).c_str()), 0);
  Frame end;
  end.id = 0x7FD;
  marker.Send(end);
  ASSERT_TRUE(WaitForText(theirs_file, "7FD#", 20s));
  kill(candump, SIGINT);
  EXPECT_TRUE(WaitForExit(candump, 5s)) << "candump did not exit on SIGINT";
  std::vector<socketcan::LoggedFrame> theirs;
  for (auto& f : socketcan::ReadCandumpLog(theirs_file)) {
    if (f.frame.id != 0x7FE && f.frame.id != 0x7FD) theirs.push_back(f);
  }
  ASSERT_EQ(theirs.size(), ours.size());
  for (std::size_t i = 0; i < ours.size(); ++i) {
    ASSERT_TRUE(socketcan::SameContents(ours[i].frame, theirs[i].frame)) << i;
    EXPECT_EQ(theirs[i].iface, "vcan1");
  }
  std::filesystem::remove(log);
  std::filesystem::remove(theirs_file);
}

}  // namespace
}  // namespace cubreach::icub_can
