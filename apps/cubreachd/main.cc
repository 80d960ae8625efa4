// cubreachd: the robot-PC daemon. This first version loads and checks its config, sets up
// logging and real-time scheduling, opens the robot backend and runs the fixed-rate loop,
// reading every joint group each cycle, until SIGTERM or SIGINT.

#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <exception>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/common/daemon_config.h"
#include "core/log.h"
#include "hal/robot.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"

namespace {

using namespace cubreach;

int RunDaemon(const app::DaemonConfig& config, const sigset_t& signals) {
  log::Setup(config.logging);

  std::unique_ptr<hal::Robot> robot = hal::Robots().Create(config.robot);
  std::vector<hal::JointGroup*> groups;
  std::vector<hal::JointState> states;
  for (const std::string& name : robot->joint_group_names()) {
    groups.push_back(robot->joint_group(name));
    states.emplace_back().Resize(groups.back()->num_joints());
  }
  spdlog::info("cubreachd: backend '{}', {} joint groups, period {} s", robot->backend(),
               groups.size(), config.loop.period_s);

  rt::Loop loop(config.loop);
  rt::EventLog events;
  std::thread signal_thread([&] {
    int signal = 0;
    sigwait(&signals, &signal);
    spdlog::info("cubreachd: signal {} received, stopping", signal);
    loop.Stop();
  });

  std::thread rt_thread([&] {
    rt::ApplyRealtimeSettings(config.realtime);
    hal::FaultMask reported = hal::kNoFault;
    loop.Run([&](const rt::CycleInfo& cycle) {
      hal::FaultMask faults = hal::kNoFault;
      for (std::size_t i = 0; i < groups.size(); ++i) {
        groups[i]->Read(&states[i]);
        faults |= states[i].any_fault();
      }
      if (faults != reported) {
        events.Post(log::Level::kWarn, "joint faults changed to mask {} at cycle {}",
                    static_cast<double>(faults), static_cast<double>(cycle.cycle));
        reported = faults;
      }
      robot->Step(cycle.period_ns);
    });
  });

  while (!loop.stop_requested()) {
    events.Drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  rt_thread.join();
  events.Drain();
  pthread_kill(signal_thread.native_handle(), SIGTERM);  // wake it if it is still waiting
  signal_thread.join();

  const rt::TimingStats::Snapshot stats = loop.stats().Take();
  spdlog::info("cubreachd: stopped after {} cycles; wake-up latency {}; overruns {}",
               loop.cycles(), rt::FormatSummary(stats.wake_latency), stats.overruns);
  log::Shutdown();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cubreachd: the cubreach daemon (control loop, safety, control socket)"};
  std::string config_file;
  app.add_option("--config", config_file, "Daemon config file (YAML)")->required();
  CLI11_PARSE(app, argc, argv);

  // Signals are taken by a dedicated thread with sigwait, so no handler runs inside the loop.
  // They are blocked before any thread starts, so that every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  try {
    app::RegisterBackends();
    const app::DaemonConfig config = app::LoadDaemonConfig(config_file);
    return RunDaemon(config, signals);
  } catch (const config::ConfigError& e) {
    fmt::print(stderr, "cubreachd: configuration error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "cubreachd: {}\n", e.what());
    return 1;
  }
}
