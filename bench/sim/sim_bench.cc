// bench/sim_bench: how fast the simulator runs, beside the goals, from one run:
//   - real-time factor, physics only (1 ms ODE steps, a 1 kHz lock-step client babbling the
//     arm): goal ≥ 20×;
//   - real-time factor with 30 Hz stereo rendering at 320×240: goal ≥ 3×;
//   - milliseconds per rendered stereo pair (320×240, and 640×480 for reference).
// Wall-clock and CPU time are both shown: on a shared machine the wall figure depends on what
// else runs (the load average is printed), the CPU figure much less.

#include <time.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <random>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "rt/clock.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"

namespace {

using namespace cubreach;

double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return fmt::format("{} {} {}", a, b, c);
}

struct Timing {
  double simulated_s{0}, wall_s{0}, cpu_s{0};
  std::uint64_t frames{0};
  double rtf() const { return simulated_s / wall_s; }
  double cpu_rtf() const { return simulated_s / cpu_s; }
};

/// A client at 1 kHz moving the right arm to a new random pose every second.
Timing Run(const sim::Scenario& scenario, const sim::SimulationOptions& options, double seconds) {
  auto simulation = std::make_shared<sim::Simulation>(scenario, options);
  auto robot = sim::MakeSimRobot(simulation);
  hal::JointGroup* arm = robot->joint_group("right_arm");
  arm->Enable();
  arm->SetControlMode(hal::ControlMode::kPosition);
  arm->SetReferenceVelocities(std::vector<double>(7, 0.8));
  std::mt19937_64 rng(1);
  hal::JointState state;
  state.Resize(7);
  hal::StereoFrame frame;
  Timing t;
  const double wall0 = static_cast<double>(rt::MonotonicNanos()) * 1e-9, cpu0 = CpuSeconds();
  const auto ticks = static_cast<int>(seconds * 1000);
  for (int i = 0; i < ticks; ++i) {
    if (i % 1000 == 0) {
      std::vector<double> q;
      for (const hal::JointLimits& l : arm->limits()) {
        const double mid = 0.5 * (l.min_position + l.max_position);
        const double half = 0.3 * (l.max_position - l.min_position);
        q.push_back(std::uniform_real_distribution<double>(mid - half, mid + half)(rng));
      }
      arm->WritePositions(q);
    }
    robot->Step(1'000'000);
    arm->Read(&state);
    if (options.render && robot->cameras()->Grab(&frame, 0) == hal::Status::kOk) ++t.frames;
  }
  t.wall_s = static_cast<double>(rt::MonotonicNanos()) * 1e-9 - wall0;
  t.cpu_s = CpuSeconds() - cpu0;
  t.simulated_s = static_cast<double>(simulation->now_ns()) * 1e-9;
  if (!simulation->healthy()) throw std::runtime_error(simulation->failure());
  return t;
}

struct PairTiming {
  double wall_ms{0}, cpu_ms{0};
};

PairTiming RenderPairs(int width, int height, int msaa, int pairs) {
  sim::Scenario s;
  s.cameras.width = width;
  s.cameras.height = height;
  s.cameras.msaa_samples = msaa;
  sim::World world(s);
  sim::Renderer renderer(world.scene());
  sim::ScenePose pose;
  world.CapturePose(&pose);
  cv::Mat left, right;
  renderer.RenderStereo(pose, &left, &right);  // warm-up: shaders, framebuffers
  const double wall0 = static_cast<double>(rt::MonotonicNanos()) * 1e-6, cpu0 = CpuSeconds();
  for (int i = 0; i < pairs; ++i) renderer.RenderStereo(pose, &left, &right);
  return {(static_cast<double>(rt::MonotonicNanos()) * 1e-6 - wall0) / pairs,
          (CpuSeconds() - cpu0) * 1e3 / pairs};
}

void Row(const std::string& what, double ours, const std::string& unit, double goal,
         bool higher_is_better, const std::string& note = "") {
  const double ratio = higher_is_better ? ours / goal : goal / ours;
  fmt::print("  {:<52} {:>9.2f} {:<3}  goal {} {:>6.1f} {:<3}  ratio {:>5.2f} {}{}\n", what, ours,
             unit, higher_is_better ? "≥" : "≤", goal, unit, ratio, ratio >= 1.0 ? "met" : "NOT met",
             note.empty() ? "" : "  (" + note + ")");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Simulator speed beside the issue's goals"};
  double physics_seconds = 20.0, render_seconds = 10.0;
  int pairs = 200;
  app.add_option("--physics-seconds", physics_seconds, "Simulated seconds, physics only");
  app.add_option("--render-seconds", render_seconds, "Simulated seconds with rendering");
  app.add_option("--pairs", pairs, "Stereo pairs to time");
  CLI11_PARSE(app, argc, argv);

  const sim::Scenario scenario;  // the demo's scenario (config/scenarios/default.yaml)
  fmt::print("sim_bench: default scenario, 1 ms physics step, 1 kHz lock-step client; load "
             "average {}\n",
             LoadAverage());

  sim::SimulationOptions physics_only;
  physics_only.render = false;
  const Timing p = Run(scenario, physics_only, physics_seconds);
  fmt::print("physics only: {:.1f} s simulated in {:.2f} s wall, {:.2f} s CPU\n", p.simulated_s,
             p.wall_s, p.cpu_s);

  sim::SimulationOptions rendering;  // frames rendered inside Step, every one of them
  const Timing r = Run(scenario, rendering, render_seconds);
  fmt::print("with 30 Hz stereo at 320x240 (MSAA {}): {:.1f} s simulated in {:.2f} s wall, "
             "{:.2f} s CPU, {} pairs\n",
             scenario.cameras.msaa_samples, r.simulated_s, r.wall_s, r.cpu_s, r.frames);

  sim::SimulationOptions threaded = rendering;
  threaded.render_thread = true;
  const Timing rt2 = Run(scenario, threaded, render_seconds);
  fmt::print("same, rendering on its own thread: {:.1f} s simulated in {:.2f} s wall, {} pairs "
             "delivered\n",
             rt2.simulated_s, rt2.wall_s, rt2.frames);

  const PairTiming small = RenderPairs(320, 240, scenario.cameras.msaa_samples, pairs);
  const PairTiming small1 = RenderPairs(320, 240, 1, pairs);
  const PairTiming big = RenderPairs(640, 480, scenario.cameras.msaa_samples, pairs / 4);

  fmt::print("\n                                                           ours            goal\n");
  Row("real-time factor, physics only (wall)", p.rtf(), "x", 20.0, true);
  Row("real-time factor, physics only (CPU)", p.cpu_rtf(), "x", 20.0, true);
  Row("real-time factor, 30 Hz stereo 320x240 (wall)", r.rtf(), "x", 3.0, true);
  Row("real-time factor, 30 Hz stereo 320x240 (CPU)", r.cpu_rtf(), "x", 3.0, true);
  Row("real-time factor, render thread (wall)", rt2.rtf(), "x", 3.0, true,
      fmt::format("{} of {} pairs", rt2.frames, r.frames));
  fmt::print("  {:<52} {:>9.2f} ms   CPU {:.2f} ms (MSAA {})\n", "stereo pair 320x240 (wall)",
             small.wall_ms, small.cpu_ms, scenario.cameras.msaa_samples);
  fmt::print("  {:<52} {:>9.2f} ms   CPU {:.2f} ms\n", "stereo pair 320x240, no MSAA (wall)",
             small1.wall_ms, small1.cpu_ms);
  fmt::print("  {:<52} {:>9.2f} ms   CPU {:.2f} ms (MSAA {})\n", "stereo pair 640x480 (wall)",
             big.wall_ms, big.cpu_ms, scenario.cameras.msaa_samples);
  // The stereo pair budget that the 3x goal leaves at 30 Hz, after the physics.
  const double budget_ms = (1000.0 / 3.0 - 1000.0 / p.rtf()) / 30.0;
  Row("stereo pair 320x240 vs the 3x budget (wall)", small.wall_ms, "ms", budget_ms, false);
  return 0;
}
