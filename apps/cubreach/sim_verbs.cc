// `cubreach sim`: runs the simulator on its own.
//
//   cubreach sim --scenario FILE [--duration S] [--record DIR] [--snapshot OUT.png]
//                [--realtime [--rate X]]
//
// The robot holds its scenario pose (every group powered, in position mode) while the world
// runs. Lock-step by default (as fast as possible); --realtime paces the world to the wall
// clock on the simulator's own stepping thread.
//
// Seam for the virtual CAN boards (`cubreach sim --can IFACE`, drivers/): RunSimulation below
// builds a paced Simulation and a SimRobot whose joint groups are safe to use from any client
// thread; `SimClients::attach` is where the boards take the groups over instead of
// HoldPose(), and the world needs to know nothing of CAN.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "apps/cubreach/verbs.h"
#include "hal/robot.h"
#include "rt/clock.h"
#include "sim/recorder.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"

namespace cubreach::cli {

namespace {

struct SimRunOptions {
  std::filesystem::path scenario;
  double duration_s{5.0};
  std::filesystem::path record;
  std::filesystem::path snapshot;
  bool realtime{false};
  double rate{1.0};
};

/// What drives the joints while the world runs: by default the robot holds its pose; the CAN
/// issue attaches its virtual boards here.
struct SimClients {
  std::function<void(sim::SimRobot&)> attach;
};

void HoldPose(sim::SimRobot& robot) {
  for (const std::string& name : robot.joint_group_names()) {
    hal::JointGroup* group = robot.joint_group(name);
    if (!group->SupportsMode(hal::ControlMode::kPosition)) continue;  // the locked torso
    hal::JointState state;
    state.Resize(group->num_joints());
    group->Read(&state);
    if (group->Enable() != hal::Status::kOk ||
        group->SetControlMode(hal::ControlMode::kPosition) != hal::Status::kOk ||
        group->WritePositions(state.position) != hal::Status::kOk) {
      throw ExitError{1, fmt::format("cannot power the simulated {}", name)};
    }
  }
}

int RunSimulation(const SimRunOptions& options, const SimClients& clients) {
  const sim::Scenario scenario = sim::LoadScenario(options.scenario);
  sim::SimulationOptions sim_options;
  sim_options.paced = options.realtime;
  sim_options.real_time_factor = options.rate;
  sim_options.render = true;
  auto simulation = std::make_shared<sim::Simulation>(scenario, sim_options);
  auto robot = sim::MakeSimRobot(simulation);

  std::optional<sim::Recorder> recorder;
  if (!options.record.empty()) {
    recorder.emplace(options.record, *simulation);
    // The pair of the initial instant already exists in lock-step (it comes later when paced).
    hal::StereoFrame first;
    sim::GroundTruth first_truth;
    if (simulation->WaitFrame(0, 0, &first, &first_truth) == hal::Status::kOk) {
      recorder->Record(first, first_truth);
    }
    simulation->SetFrameCallback(
        [&recorder](const hal::StereoFrame& frame, const sim::GroundTruth& truth) {
          recorder->Record(frame, truth);
        });
  }
  clients.attach(*robot);

  const auto duration_ns = static_cast<std::int64_t>(options.duration_s * 1e9);
  const std::int64_t wall0 = rt::MonotonicNanos();
  if (options.realtime) {
    simulation->Start();
    while (simulation->healthy() && simulation->now_ns() < duration_ns) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    simulation->Stop();
  } else {
    constexpr std::int64_t kTick = 10'000'000;  // 10 ms per Step
    while (simulation->now_ns() < duration_ns && simulation->healthy()) {
      robot->Step(std::min(kTick, duration_ns - simulation->now_ns()));
    }
  }
  const double wall_s = static_cast<double>(rt::MonotonicNanos() - wall0) * 1e-9;
  simulation->SetFrameCallback(nullptr);
  if (!simulation->healthy()) throw ExitError{1, simulation->failure()};

  if (!options.snapshot.empty()) {
    const sim::Snapshot snapshot = simulation->TakeSnapshot();
    sim::WritePngAtomically(options.snapshot, sim::ComposeSnapshot(snapshot));
    fmt::print("snapshot: {}\n", options.snapshot.string());
  }
  const double sim_s = static_cast<double>(simulation->now_ns()) * 1e-9;
  fmt::print("scenario '{}': {:.3f} s simulated in {:.3f} s ({:.1f}× real time{})\n", scenario.name,
             sim_s, wall_s, wall_s > 0 ? sim_s / wall_s : 0.0,
             options.realtime ? fmt::format(", paced; worst lag {:.1f} ms",
                                            static_cast<double>(simulation->max_lag_ns()) * 1e-6)
                              : "");
  if (recorder) {
    fmt::print("recorded {} stereo pairs and their ground truth in {}\n", recorder->frames(),
               recorder->dir().string());
  }
  return 0;
}

}  // namespace

void AddSimVerbs(CLI::App* app) {
  auto options = std::make_shared<SimRunOptions>();
  CLI::App* verb = app->add_subcommand(
      "sim",
      "Run the ODE simulator of the iCub arm and head on its own (stereo cameras, ball, table)");
  verb->add_option("--scenario", options->scenario, "Scenario file (config/scenarios/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  verb->add_option("--duration", options->duration_s, "Simulated seconds to run")
      ->check(CLI::Range(0.0, 86400.0))
      ->default_val(5.0);
  verb->add_option("--record", options->record,
                   "Write the stereo frames (PNG) and their ground truth (JSON lines) here");
  verb->add_option("--snapshot", options->snapshot,
                   "Write one PNG of the scene (world camera, both eyes) at the end");
  verb->add_flag("--realtime", options->realtime, "Pace the world to the wall clock");
  verb->add_option("--rate", options->rate, "With --realtime: simulated seconds per second")
      ->check(CLI::Range(0.01, 1000.0))
      ->default_val(1.0);
  verb->callback([options] {
    SimClients clients{HoldPose};
    const int code = RunSimulation(*options, clients);
    if (code != 0) throw ExitError{code, ""};
  });
}

}  // namespace cubreach::cli
