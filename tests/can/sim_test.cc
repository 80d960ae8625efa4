// The `can` backend drives the simulated arm (the ODE world of sim/) through virtual boards:
// set-points reach the joints, and the motion is the one the in-process `sim` backend gives
// for the same set-points. `Vcan/...` through a kernel's vcan (run-in-uml.sh), `Memory/...`
// through the in-process bus.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "sim/sim_robot.h"
#include "tests/can/rig.h"

namespace cubreach::icub_can {
namespace {

using namespace can_testing;  // the rig (rig.h)

std::unique_ptr<sim::SimRobot> LockStepSim() {
  sim::SimBackendOptions o;
  o.render = false;  // joints only
  o.paced = false;   // the board server steps it, 1 ms per board tick
  return sim::MakeSimRobot(o);
}

class SimThroughCan : public ::testing::TestWithParam<Transport> {};

// One trial of the test below: the RMS difference to the `sim` backend driven directly [rad]
// and the delay that fits best [ms]; every joint must reach its set-point.
struct CanVsSim {
  double rms{std::numeric_limits<double>::infinity()};
  int lag_ms{0};
};
CanVsSim DriveTheSimulatedArmThroughTheBoards(Transport transport) {
  CanVsSim result;
  Rig rig(transport, ExampleBuses(), {}, true, LockStepSim());
  hal::JointGroup* arm = rig.Host().joint_group("right_arm");
  EXPECT_EQ(arm->SetControlMode(hal::ControlMode::kDirect), hal::Status::kOk);
  EXPECT_EQ(arm->Enable(), hal::Status::kOk);
  const std::size_t n = arm->num_joints();
  // 200 ms for the world to settle after enabling, and the boards heard without a fault.
  std::this_thread::sleep_for(200ms);
  hal::JointState start;
  EXPECT_TRUE(Eventually([&] { return (start = ReadAll(arm)).any_fault() == hal::kNoFault; }))
      << hal::DescribeFaults(start.any_fault());

  // 10 degrees away from the start pose on every joint, smoothly, then a hold.
  std::vector<double> command(n);
  auto profile = [&](double t, std::size_t i) {
    const double s = std::min(1.0, t / 1.0);
    const double shape = s * s * (3 - 2 * s);
    const double direction = start.position[i] < Center(arm->limits()[i]) ? 1.0 : -1.0;
    return start.position[i] + direction * 10.0 * kRadPerDeg * shape;
  };
  struct Sample {
    double t;
    std::vector<double> command, measured;
  };
  std::vector<Sample> samples;
  Every(5ms, 2000ms, [&](double t) {
    for (std::size_t i = 0; i < n; ++i) command[i] = profile(t, i);
    const hal::JointState s = ReadAll(arm);
    arm->WritePositions(command);
    samples.push_back({t, command, s.position});
  });
  const hal::JointState end = ReadAll(arm);
  EXPECT_EQ(end.any_fault(), hal::kNoFault) << hal::DescribeFaults(end.any_fault());
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(end.position[i], command[i], 0.5 * kRadPerDeg) << "joint " << i << " reached its set-point";
  }

  // The same set-point timeline given straight to the `sim` backend, in lock-step 1 ms steps,
  // from the same pose.
  auto reference = LockStepSim();
  hal::JointGroup* direct = reference->joint_group("right_arm");
  if (direct == nullptr) {
    ADD_FAILURE() << "the sim backend has no right_arm";
    return result;
  }
  EXPECT_EQ(direct->Enable(), hal::Status::kOk);
  EXPECT_EQ(direct->SetControlMode(hal::ControlMode::kDirect), hal::Status::kOk);
  hal::JointState ds;
  ds.Resize(n);
  std::vector<std::vector<double>> trace;
  // Settle the reference at the start pose first, as the boards' world was.
  for (int ms = 0; ms < 500; ++ms) {
    direct->WritePositions(start.position);
    reference->Step(1'000'000);
  }
  std::size_t k = 0;
  for (int ms = 0; ms <= 2000; ++ms) {
    while (k + 1 < samples.size() && samples[k + 1].t <= ms * 1e-3) ++k;
    direct->WritePositions(samples[k].command);
    reference->Step(1'000'000);
    direct->Read(&ds);
    trace.push_back(ds.position);
  }
  auto rms_at = [&](int lag_ms) {
    double sum = 0;
    int count = 0;
    for (const Sample& sample : samples) {
      const int ms = static_cast<int>(std::lround(sample.t * 1e3)) - lag_ms;
      if (sample.t < 0.1 || ms < 0 || ms >= static_cast<int>(trace.size())) continue;
      for (std::size_t i = 0; i < n; ++i) {
        const double d = sample.measured[i] - trace[ms][i];
        sum += d * d;
        ++count;
      }
    }
    return std::sqrt(sum / std::max(1, count));
  };
  int best = 0;
  for (int lag = 0; lag <= 60; ++lag) {
    if (rms_at(lag) < rms_at(best)) best = lag;
  }
  std::printf("CAN path vs sim backend: delay %d ms, RMS %.5f rad (%.5f rad without the delay)\n",
              best, rms_at(best), rms_at(0));
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(end.position[i], trace.back()[i], 0.3 * kRadPerDeg) << "joint " << i;
  }
  result.rms = rms_at(best);
  result.lag_ms = best;
  return result;
}

TEST_P(SimThroughCan, SetpointsReachTheSimulatedArmAsWithTheSimBackendItself) {
  // A busy machine makes the boards' ticks slip behind the wall clock the commands follow, so
  // up to three trials are run, each checked for arrival; the best must be within 0.3 degrees
  // RMS of the sim backend's own motion, at most 40 ms behind it.
  constexpr double kBound = 0.3 * kRadPerDeg;
  CanVsSim best;
  for (int trial = 0; trial < 3 && !(best.rms < kBound && best.lag_ms <= 40); ++trial) {
    const CanVsSim t = DriveTheSimulatedArmThroughTheBoards(GetParam());
    if (HasFailure()) return;
    if (t.rms < best.rms) best = t;
  }
  EXPECT_LE(best.lag_ms, 40);
  EXPECT_LT(best.rms, kBound);
}

INSTANTIATE_TEST_SUITE_P(Vcan, SimThroughCan, ::testing::Values(Transport::kVcan));
INSTANTIATE_TEST_SUITE_P(Memory, SimThroughCan, ::testing::Values(Transport::kMemory));

}  // namespace
}  // namespace cubreach::icub_can
