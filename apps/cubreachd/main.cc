// cubreachd: the robot-PC daemon. It loads and checks its config, sets up logging and real-time
// scheduling, opens the robot backend and runs the fixed-rate loop until SIGTERM or SIGINT.
// Each cycle reads every joint group, runs the fault monitor and the supervisor, and puts the
// arm in its safe state in the cycle a fault appears (daemon_cycle.h). The control socket
// serves `status`, `hold` and `idle` (docs/daemon.md).

#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/daemon_cycle.h"
#include "apps/cubreachd/recording.h"
#include "core/log.h"
#include "hal/robot.h"
#include "rt/clock.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"

namespace {

using namespace cubreach;

int RunDaemon(const app::DaemonConfig& config, const std::filesystem::path& config_file,
              const sigset_t& signals) {
  log::Setup(config.logging);

  std::unique_ptr<hal::Robot> robot = hal::Robots().Create(config.robot);
  std::vector<hal::JointGroup*> groups;
  for (const std::string& name : robot->joint_group_names()) {
    groups.push_back(robot->joint_group(name));
  }
  spdlog::info("cubreachd: backend '{}', {} joint groups, period {} s, safe state {}",
               robot->backend(), groups.size(), config.loop.period_s,
               control::ToString(config.safety.safe_state));

  rt::Loop loop(config.loop);
  rt::EventLog events;
  daemon::DaemonCycle cycle(groups, config.safety, &events);
  // Recording (`record start|stop`): the loop fills a row after each cycle; a writer thread
  // writes them. Declared before the socket, which uses it.
  daemon::RecordingSetup recording;
  recording.dir = config.recording.dir;
  recording.every_n_cycles = config.recording.every_n_cycles;
  recording.backend = robot->backend();
  recording.config_file = std::filesystem::absolute(config_file);
  recording.period_s = config.loop.period_s;
  daemon::DaemonRecorder recorder(groups, recording);

  daemon::ControlSocketOptions socket_options;
  socket_options.path = config.control.socket;
  socket_options.group = config.control.group;
  socket_options.max_clients = config.control.max_clients;
  // Declared after `cycle`, so that it stops (and no handler runs) before the cycle goes.
  daemon::ControlSocket socket(socket_options, [&](const daemon::Request& request) {
    if (request.command == daemon::Command::kRecord) return recorder.Handle(request);
    nlohmann::json reply = cycle.Handle(request);
    if (request.command == daemon::Command::kStatus && reply.value("ok", false)) {
      const rt::TimingStats::Snapshot stats = loop.stats().Take();
      const auto& w = stats.wake_latency;
      reply["result"]["loop"] = {
          {"cycles", loop.cycles()},
          {"period_s", config.loop.period_s},
          {"overruns", stats.overruns},
          {"missed_periods", stats.missed_periods},
          {"wake_latency_us", {{"p50", w.p50_us}, {"p99", w.p99_us}, {"max", w.max_us}}},
          {"compute_us_max", stats.compute.max_us},
          {"events_dropped", events.dropped()}};
      reply["result"]["recording"] = recorder.Status();
    }
    return reply;
  });
  spdlog::info("cubreachd: control socket at {}", socket_options.path.string());

  std::thread signal_thread([&] {
    int signal = 0;
    sigwait(&signals, &signal);
    spdlog::info("cubreachd: signal {} received, stopping", signal);
    loop.Stop();
  });

  std::thread rt_thread([&] {
    rt::ApplyRealtimeSettings(config.realtime);
    hal::FaultMask reported = hal::kNoFault;
    loop.Run([&](const rt::CycleInfo& info) {
      cycle.Run(info);
      // Every change of the flags is logged, also those after a fault latched.
      hal::FaultMask faults = hal::kNoFault;
      for (const hal::JointState& state : cycle.joint_states()) faults |= state.any_fault();
      if (faults != reported) {
        events.Post(log::Level::kWarn, "joint faults changed to mask {} at cycle {}",
                    static_cast<double>(faults), static_cast<double>(info.cycle));
        reported = faults;
      }
      robot->Step(info.period_ns);
      recorder.Record(info, cycle, rt::MonotonicNanos());
    });
  });
  socket.Start();

  while (!loop.stop_requested()) {
    events.Drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  rt_thread.join();
  socket.Stop();
  if (recorder.recording()) {
    try {
      recorder.Stop(/*loop_running=*/false);  // flushed and finished
    } catch (const std::exception& e) {
      spdlog::error("cubreachd: recording: {}", e.what());
    }
  }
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
    return RunDaemon(config, config_file, signals);
  } catch (const config::ConfigError& e) {
    fmt::print(stderr, "cubreachd: configuration error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "cubreachd: {}\n", e.what());
    return 1;
  }
}
