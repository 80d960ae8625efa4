// cubreachd: the robot-PC daemon. It loads and checks its config, sets up logging and real-time
// scheduling, opens the robot backend, enables its joint groups and runs the fixed-rate loop.
// Each cycle reads every joint group, runs the fault monitor and the supervisor, and puts the
// arm in its safe state in the cycle a fault appears (daemon_cycle.h). The control socket
// serves the commands of protocol.h (docs/daemon.md): the supervisor's through the cycle,
// `reload`, `record` and the sim backend's `ball` here. SIGTERM, SIGINT
// and `shutdown` put the arm in its safe state through the loop, then stop; SIGHUP and
// `reload` re-read the config (reload.h). Under systemd (Type=notify) it says READY once the
// loop runs, keeps a STATUS line and pings the watchdog while the loop's cycles advance.

#include <pthread.h>
#include <signal.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/activities.h"
#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/daemon_cycle.h"
#include "apps/cubreachd/dds_commands.h"
#include "apps/cubreachd/dds_publisher.h"
#include "apps/cubreachd/image_publisher.h"
#include "apps/cubreachd/recording.h"
#include "apps/cubreachd/reload.h"
#include "apps/cubreachd/sim_ball.h"
#include "apps/cubreachd/status_json.h"
#include "apps/cubreachd/systemd_notify.h"
#include "core/log.h"
#include "hal/robot.h"
#include "rt/clock.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"

namespace {

using namespace cubreach;
using Clock = std::chrono::steady_clock;

// Powers every group before the loop's first cycle (Enable may block: never from the loop).
// A busy bus is retried for up to `timeout`; a group that stays disabled is logged, and its
// postures are then refused (status shows `enabled` and `last_command`).
void EnableGroups(const std::vector<hal::JointGroup*>& groups, std::chrono::milliseconds timeout) {
  for (hal::JointGroup* group : groups) {
    const auto deadline = Clock::now() + timeout;
    hal::Status status = group->Enable();
    while (status == hal::Status::kBusy && Clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      status = group->Enable();
    }
    if (status == hal::Status::kOk) {
      spdlog::info("cubreachd: joint group {} enabled", group->name());
    } else if (status == hal::Status::kUnsupported) {
      spdlog::info("cubreachd: joint group {} is locked (it takes no commands)", group->name());
    } else {
      spdlog::error("cubreachd: joint group {} could not be enabled: {}", group->name(),
                    hal::ToString(status));
    }
  }
}

// Before the first cycle, in the loop's thread after its real-time set-up (mlockall alone can
// take long enough for broadcasts to queue up): the robot configured (hal::Robot::Configure:
// the `can` backend waits until every board is heard afresh, so that the loop does not start
// in FAULT on a board still coming up, nor on the backlog queued while the daemon started
// (Enable's waits, loading the model and the colours), which is read oldest first and makes
// boards look silent that are not), then every group activated (hal/lifecycle.h). Faults left
// after that are the fault monitor's to decide; a group left in error rejoins by `hold`.
void ConfigureRobot(hal::Robot& robot, const std::vector<hal::JointGroup*>& groups) {
  const hal::ConfigureResult configured = robot.Configure();
  if (configured.status != hal::Status::kOk) {
    spdlog::error("cubreachd: {}: the loop starts in FAULT", configured.message);
  } else if (!configured.message.empty()) {
    spdlog::info("cubreachd: {}", configured.message);
  }
  for (hal::JointGroup* group : groups) {
    const hal::Status status = group->Activate();
    if (status != hal::Status::kOk && status != hal::Status::kUnsupported &&
        status != hal::Status::kNotEnabled) {  // not enabled: logged by EnableGroups
      spdlog::error("cubreachd: joint group {} not activated: {} (it rejoins by `hold`)",
                    group->name(), hal::ToString(status));
    }
  }
  hal::FaultMask faults = hal::kNoFault;
  for (hal::JointGroup* group : groups) {
    hal::JointState state;
    state.Resize(group->num_joints());
    group->Read(&state);
    faults |= state.any_fault();
  }
  if (faults != hal::kNoFault) {
    spdlog::warn("cubreachd: joint faults before the loop starts: {} (the fault monitor decides)",
                 hal::DescribeFaults(faults));
  }
}

std::string SystemdStatusLine(const daemon::DaemonStatus& s) {
  std::string line = fmt::format("{}, cycle {}", daemon::ToString(s.state), s.cycle);
  if (s.fault.faulted()) line += fmt::format(", fault: {}", s.fault.text());
  if (s.stopping) line += ", stopping";
  return line;
}

int RunDaemon(const std::string& config_file, const app::DaemonConfig& config,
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

  EnableGroups(groups, std::chrono::milliseconds(5000));

  rt::Loop loop(config.loop);
  rt::EventLog events;
  daemon::DaemonCycle cycle(groups, daemon::TunablesOf(config), &events);

  // Tracking and reaching, when the config asks for vision or a model.
  std::unique_ptr<hal::StereoCamera> own_cameras;
  std::unique_ptr<daemon::Activities> activities;
  if (!config.vision.colors.empty() || !config.model.file.empty() ||
      !config.model.dataset.empty()) {
    hal::StereoCamera* cameras = nullptr;
    if (config.cameras.backend == app::kRobotCameras) {
      cameras = robot->cameras();
      if (cameras == nullptr && !config.vision.colors.empty()) {
        throw std::runtime_error(fmt::format(
            "cameras: the {} backend has no cameras of its own; choose a camera backend",
            robot->backend()));
      }
    } else {
      own_cameras = hal::Cameras().Create(config.cameras);
      cameras = own_cameras.get();
    }
    activities = std::make_unique<daemon::Activities>(config, robot.get(), cameras, &events);
    cycle.AttachActivities(activities.get());
    activities->StartVision();
    spdlog::info("cubreachd: activities on: cameras '{}', model {}, dataset {}",
                 cameras != nullptr ? config.cameras.backend : "none",
                 activities->has_model()     ? activities->model_source() + " (loaded)"
                 : config.model.file.empty() ? std::string("none")
                                             : config.model.file.string() + " (not trained yet)",
                 config.model.dataset.empty() ? "none" : config.model.dataset.string());
  }
  // Absolute, so that errors name the file wherever the daemon was started from.
  daemon::Reloader reloader(std::filesystem::absolute(config_file), config, &cycle,
                            activities.get());
  // Recording (`record start|stop`): the loop fills a row after each cycle; a writer thread
  // writes them. Declared before the socket, which uses it.
  daemon::RecordingSetup recording;
  recording.dir = config.recording.dir;
  recording.every_n_cycles = config.recording.every_n_cycles;
  recording.backend = robot->backend();
  recording.config_file = std::filesystem::absolute(config_file);
  recording.period_s = config.loop.period_s;
  recording.marker_names = app::MarkerNames(config.vision);
  daemon::DaemonRecorder recorder(groups, recording);
  // The cycle steps the robot and feeds the recorder itself (daemon_cycle.h: Run).
  cycle.AttachRobot(robot.get());
  cycle.AttachObserver(&recorder);

  // `status`: the cycle's, with the loop's timing, the recording and the activity. Read by
  // the socket's thread and by the DDS publisher's.
  const auto status_reply = [&](std::uint64_t id) {
    daemon::Request request;
    request.id = id;
    request.command = daemon::Command::kStatus;
    nlohmann::json reply = daemon::ReplyToJson(cycle.Handle(request));
    if (!reply.value("ok", false)) return reply;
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
    if (activities) reply["result"]["activity"].update(activities->Info());
    return reply;
  };

  // ROS 2 over DDS (`dds` section): the publisher is fed by the cycle's telemetry like the
  // recorder; commands taken from the graph go through the control socket (dds_commands.h).
  std::unique_ptr<dds::Participant> dds_participant;
  std::unique_ptr<daemon::DdsPublisher> dds_publisher;
  std::unique_ptr<daemon::DdsCommandSubscriber> dds_commands;
  std::shared_ptr<daemon::DdsImagePublisher> dds_images;  // the vision thread's pairs
  if (config.dds.enabled) {
    dds_participant = std::make_unique<dds::Participant>(config.dds);
    dds_publisher = std::make_unique<daemon::DdsPublisher>(
        *dds_participant, groups, config.loop.period_s,
        [&] { return status_reply(0).value("result", nlohmann::json()); },
        app::MarkerNames(config.vision));
    cycle.AttachObserver(dds_publisher.get());
    if (config.dds.accept_commands) {
      dds_commands =
          std::make_unique<daemon::DdsCommandSubscriber>(*dds_participant, config.control.socket);
    }
    // Images (image_publisher.h): offered by the vision thread, written by a thread of their own.
    if (dds::Publishes(config.dds, dds::kImagesTopic)) {
      if (activities) {
        dds_images = std::make_shared<daemon::DdsImagePublisher>(
            *dds_participant, config.dds.images_rate_hz, [&robot] { return robot->now_ns(); });
        activities->SetFrameSink(dds_images);
      } else {
        spdlog::warn("cubreachd: dds: topic images asked for, but there is no vision thread");
      }
    }
    spdlog::info("cubreachd: dds: domain {} on interface {}, topics {}; commands {}",
                 config.dds.domain_id, config.dds.interface, fmt::join(config.dds.topics, ", "),
                 dds_commands ? "accepted (cubreach/reach_goal)" : "not accepted");
  }

  daemon::ControlSocketOptions socket_options;
  socket_options.path = config.control.socket;
  socket_options.group = config.control.group;
  socket_options.max_clients = config.control.max_clients;
  socket_options.idle_timeout_s = config.control.idle_timeout_s;
  socket_options.request_timeout_s = config.control.request_timeout_s;
  // Declared after `cycle`, so that it stops (and no handler runs) before the cycle goes.
  daemon::ControlSocket socket(socket_options, [&](const daemon::Request& request) {
    if (request.command == daemon::Command::kReload) return reloader.Reload(request.id);
    if (request.command == daemon::Command::kShutdown) {
      spdlog::info("cubreachd: shutdown requested over the control socket");
    }
    if (request.command == daemon::Command::kRecord) return recorder.Handle(request);
    if (request.command == daemon::Command::kBall)
      return daemon::MoveSimulatorBall(*robot, request);
    if (request.command == daemon::Command::kStatus) {
      nlohmann::json reply = status_reply(request.id);
      if (dds_publisher && reply.value("ok", false)) {
        reply["result"]["dds"] = dds_publisher->Status();
        if (dds_commands) reply["result"]["dds"]["commands"] = dds_commands->Status();
        if (dds_images) reply["result"]["dds"]["images"] = dds_images->Status();
      }
      return reply;
    }
    return daemon::ReplyToJson(cycle.Handle(request));
  });
  spdlog::info("cubreachd: control socket at {}", socket_options.path.string());

  // SIGTERM / SIGINT: the loop puts the arm in its safe state, then stops. SIGHUP: reload.
  std::atomic<bool> signals_done{false};
  std::thread signal_thread([&] {
    pthread_setname_np(pthread_self(), "cubreachd-sig");
    while (true) {
      int signal = 0;
      if (sigwait(&signals, &signal) != 0) continue;
      if (signals_done.load()) return;
      if (signal == SIGHUP) {
        spdlog::info("cubreachd: SIGHUP: reloading {}", config_file);
        (void)reloader.Reload(0);
        continue;
      }
      spdlog::info("cubreachd: signal {} received: the arm to its safe state, then stopping",
                   signal);
      cycle.RequestShutdown();
    }
  });

  std::thread rt_thread([&] {
    // Named, for `top -H` and `ps -L` (and the test that stops only this thread).
    pthread_setname_np(pthread_self(), "cubreachd-rt");
    rt::ApplyRealtimeSettings(config.realtime);
    ConfigureRobot(*robot, groups);
    loop.Run([&](const rt::CycleInfo& info) {
      cycle.Run(info);  // the whole cycle: read … write, Step, telemetry
      // Only once the safe state was commanded (daemon_cycle.h: RequestShutdown).
      if (cycle.shutdown_done()) loop.Stop();
    });
  });
  socket.Start();
  if (dds_publisher) dds_publisher->Start();
  if (dds_commands) dds_commands->Start();
  if (dds_images) dds_images->Start();

  // The main thread: the log, and systemd (READY once the loop has run a few cycles, STATUS
  // once a second, watchdog pings only while the loop's cycle counter advances).
  daemon::SystemdNotifier notifier;
  if (notifier.active()) {
    spdlog::info("cubreachd: systemd notification on, watchdog interval {} ms",
                 notifier.watchdog_interval().count() / 1000);
  }
  bool ready = false;
  bool stopping_said = false;
  auto next_status = Clock::now();
  auto next_ping = Clock::now();
  std::optional<Clock::time_point> shutdown_deadline;
  while (!loop.stop_requested()) {
    events.Drain();
    if (activities) activities->Service();
    const auto now = Clock::now();
    if (!ready && loop.cycles() >= 3) {
      ready = true;
      notifier.Ready(SystemdStatusLine(cycle.status()));
      spdlog::info("cubreachd: ready (the loop runs)");
      next_status = now + std::chrono::seconds(1);
    }
    if (ready && now >= next_status) {
      notifier.Status(SystemdStatusLine(cycle.status()));
      next_status = now + std::chrono::seconds(1);
    }
    if (ready && notifier.watchdog_interval().count() > 0 && now >= next_ping) {
      notifier.PingIfProgressing(loop.cycles());
      next_ping = now + notifier.watchdog_interval();
    }
    if (cycle.shutdown_requested()) {
      if (!stopping_said) {
        stopping_said = true;
        notifier.Stopping();
        shutdown_deadline = now + std::chrono::seconds(2);
      } else if (now > *shutdown_deadline) {
        // The loop did not run the shutdown (stalled): stop it without the safe state.
        spdlog::error("cubreachd: the loop did not command the safe state within 2 s; stopping");
        loop.Stop();
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  rt_thread.join();
  if (dds_commands) dds_commands->Stop();  // before the socket stops: it may be asking it
  if (dds_publisher) dds_publisher->Stop();
  if (dds_images) {
    activities->SetFrameSink(nullptr);
    dds_images->Stop();
  }
  if (activities) activities->StopVision();
  if (!stopping_said) notifier.Stopping();
  socket.Stop();  // after the loop: a `shutdown` reply was written before the socket polls again
  // Nothing uses the activities now; a training that runs stops (saving nothing) while the log
  // still takes its lines.
  activities.reset();
  if (recorder.recording()) {
    try {
      recorder.Stop(/*loop_running=*/false);  // flushed and finished
    } catch (const std::exception& e) {
      spdlog::error("cubreachd: recording: {}", e.what());
    }
  }
  events.Drain();
  signals_done.store(true);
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
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  try {
    app::RegisterBackends();
    const app::DaemonConfig config = app::LoadDaemonConfig(config_file);
    return RunDaemon(config_file, config, signals);
  } catch (const config::ConfigError& e) {
    fmt::print(stderr, "cubreachd: configuration error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "cubreachd: {}\n", e.what());
    return 1;
  }
}
