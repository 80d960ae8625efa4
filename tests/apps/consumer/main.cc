// Uses the installed libraries: runs the loop for a few cycles against the fake robot.
#include <cstdio>

#include "hal/fake/fake_robot.h"
#include "rt/loop.h"

int main() {
  cubreach::hal::fake::FakeRobot robot(cubreach::hal::fake::FakeRobotOptions{});
  cubreach::rt::Loop loop(cubreach::rt::LoopConfig{.period_s = 0.001});
  loop.Run([&](const cubreach::rt::CycleInfo& c) { robot.Step(c.period_ns); }, 10);
  std::printf("%llu cycles, %zu groups\n", static_cast<unsigned long long>(loop.cycles()),
              robot.joint_group_names().size());
  return loop.cycles() == 10 ? 0 : 1;
}
