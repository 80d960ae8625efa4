// `cubreach sim`: runs the simulator on its own.
//
//   cubreach sim --scenario FILE [--duration S] [--record DIR] [--snapshot OUT.png]
//                [--realtime [--rate X]]
//                [--can IFACE[,IFACE2] [--can-config FILE]] [--shm NAME]
//                [--dds [--dds-domain N] [--dds-prefix P] [--dds-max-rate HZ]]
//
// The robot holds its scenario pose (every group powered, in position mode) while the world
// runs. Lock-step by default (as fast as possible); --realtime paces the world to the wall
// clock on the simulator's own stepping thread.
//
// --can / --shm make it the world behind the simulated robot PC (docs/sim.md, "The simulator
// as a robot"): paced, running until SIGINT/SIGTERM (or --duration), the virtual iCub boards
// of --can-config's buses on the interfaces named (icub_can::BoardServer, attached through
// `SimClients::attach` instead of HoldPose(): the world knows nothing of CAN), and every
// rendered pair published to the shared-memory ring NAME (drivers/shm_camera) for the `shm`
// camera backend; with --dds, also as two sensor_msgs/Image topics on the ROS 2 graph
// (drivers/dds_camera, loopback only by default) for the `dds` camera backend. There SIGUSR1 takes
// the ball aside and SIGUSR2 puts it back, as the operator's hands do on the robot (out of the
// babbling arm's way).

#include <pthread.h>
#include <sched.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "apps/cubreach/verbs.h"
#include "drivers/dds_camera/dds_frame_publisher.h"
#include "drivers/icub_can/virtual_board_server.h"
#include "drivers/shm_camera/shm_frame_publisher.h"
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
  // Serving the robot PC (--can, --shm): paced, until a signal when no --duration is given.
  std::string can;  ///< IFACE[,IFACE2]
  std::filesystem::path can_config{"config/can/vcan-right-arm-head.yaml"};
  std::string shm;  ///< /NAME
  bool dds{false};  ///< publish the eyes as sensor_msgs/Image topics
  int dds_domain{0};
  std::string dds_prefix{"cubreach"};
  double dds_max_rate_hz{0.0};  ///< 0: every rendered pair
  int rt_priority{0};           ///< SCHED_FIFO priority of the boards' thread; 0 = none
  double wake_ms{1.0};          ///< how often the boards' thread runs their 1 ms ticks
  bool duration_given{false};
  bool serving() const { return !can.empty() || !shm.empty() || dds; }
};

std::atomic<bool> g_stop{false};
void OnSignal(int) {
  g_stop.store(true);
}
// SIGUSR1 / SIGUSR2: the operator's hands take the ball aside / put it back (serving only).
std::atomic<int> g_ball_request{0};  // 0 none, 1 aside, 2 back
void OnBallSignal(int signal) {
  g_ball_request.store(signal == SIGUSR1 ? 1 : 2);
}

/// What drives the joints while the world runs: by default the robot holds its pose; the CAN
/// issue attaches its virtual boards here.
struct SimClients {
  std::function<void(sim::SimRobot&)> attach;
};

/// Powers every group not in `skip` in position mode at its current pose.
void HoldPose(sim::SimRobot& robot, const std::set<std::string>& skip) {
  for (const std::string& name : robot.joint_group_names()) {
    if (skip.contains(name)) continue;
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

void HoldPose(sim::SimRobot& robot) {
  HoldPose(robot, {});
}

std::vector<std::string> SplitInterfaces(const std::string& list) {
  std::vector<std::string> out;
  std::string item;
  for (char c : list + ",") {
    if (c != ',') {
      item += c;
    } else if (!item.empty()) {
      out.push_back(item);
      item.clear();
    }
  }
  return out;
}

/// The buses of `options.can_config` on the interfaces --can names (each must be in it).
std::vector<icub_can::BusConfig> ServedBuses(const SimRunOptions& options) {
  const std::vector<icub_can::BusConfig> all = LoadCanBuses(options.can_config.string());
  std::vector<icub_can::BusConfig> served;
  for (const std::string& iface : SplitInterfaces(options.can)) {
    auto it = std::find_if(all.begin(), all.end(),
                           [&](const icub_can::BusConfig& b) { return b.interface == iface; });
    if (it == all.end()) {
      std::string known;
      for (const auto& b : all) known += (known.empty() ? "" : ", ") + b.interface;
      throw ExitError{2, fmt::format("--can {}: {} has no bus on {} (its buses: {})", options.can,
                                     options.can_config.string(), iface, known)};
    }
    served.push_back(*it);
  }
  if (served.empty()) throw ExitError{2, fmt::format("--can '{}': no interface", options.can)};
  return served;
}

/// The world behind a simulated robot PC: paced, the boards on their buses, the frames in
/// shared memory, until a signal or the duration.
int ServeRobot(const SimRunOptions& options) {
  if (!options.shm.empty()) {
    if (auto problem = shm_camera::CheckName(options.shm)) {
      throw ExitError{2, fmt::format("--shm: {}", *problem)};
    }
  }
  std::vector<icub_can::BusConfig> buses;
  if (!options.can.empty()) buses = ServedBuses(options);
  const sim::Scenario scenario = sim::LoadScenario(options.scenario);
  sim::SimulationOptions sim_options;
  sim_options.paced = true;
  sim_options.real_time_factor = options.rate;
  sim_options.render = !options.shm.empty() || options.dds;
  auto simulation = std::make_shared<sim::Simulation>(scenario, sim_options);
  auto robot = sim::MakeSimRobot(simulation);

  std::unique_ptr<shm_camera::ShmFramePublisher> publisher;
  if (!options.shm.empty()) {
    shm_camera::RingGeometry geometry;
    geometry.left = robot->sim_cameras()->intrinsics(hal::Eye::kLeft);
    geometry.right = robot->sim_cameras()->intrinsics(hal::Eye::kRight);
    geometry.width = geometry.left.width;
    geometry.height = geometry.left.height;
    try {
      publisher = std::make_unique<shm_camera::ShmFramePublisher>(options.shm, geometry);
    } catch (const std::exception& e) {
      throw ExitError{1, fmt::format("--shm {}: {}", options.shm, e.what())};
    }
    fmt::print("publishing the stereo pairs ({}x{}) to shared memory {}\n", geometry.width,
               geometry.height, options.shm);
  }
  std::unique_ptr<dds_camera::DdsFramePublisher> dds_publisher;
  if (options.dds) {
    dds::DdsTransport transport;  // loopback, no multicast, 127.0.0.1: this host only
    transport.domain_id = options.dds_domain;
    dds_camera::DdsFramePublisherOptions dds_options;
    dds_options.topic_prefix = options.dds_prefix;
    dds_options.max_rate_hz = options.dds_max_rate_hz;
    try {
      dds_publisher = std::make_unique<dds_camera::DdsFramePublisher>(transport, dds_options);
    } catch (const std::exception& e) {
      throw ExitError{1, fmt::format("--dds: {}", e.what())};
    }
    fmt::print("publishing the stereo pairs to DDS domain {} on {}: {} and {}\n",
               options.dds_domain, transport.interface, dds_publisher->topic_name(hal::Eye::kLeft),
               dds_publisher->topic_name(hal::Eye::kRight));
  }
  if (publisher || dds_publisher) {
    // On the rendering thread, once per pair: a copy into the ring (never a wait) and the
    // DDS samples. The stamps go out on CLOCK_MONOTONIC, the robot PC's clock (the `can`
    // backend's; DDS sends them on the wall clock, shifted back by its reader): the capture's
    // simulated time is mapped through the paced world's present (simulated seconds run at
    // `rate` wall seconds' pace), so that the daemon can tell a frame's age.
    simulation->SetFrameCallback([p = publisher.get(), d = dds_publisher.get(),
                                  sim = simulation.get(), rate = options.rate](
                                     const hal::StereoFrame& frame, const sim::GroundTruth&) {
      const std::int64_t mono_now = rt::MonotonicNanos();
      const std::int64_t sim_now = sim->now_ns();
      auto to_monotonic = [&](std::int64_t sim_ns) {
        return mono_now - static_cast<std::int64_t>(static_cast<double>(sim_now - sim_ns) / rate);
      };
      hal::StereoFrame stamped;
      stamped.left = frame.left;  // shared, not copied: the ring copies the pixels
      stamped.right = frame.right;
      stamped.sequence = frame.sequence;
      stamped.left_capture_ns = to_monotonic(frame.left_capture_ns);
      stamped.right_capture_ns = to_monotonic(frame.right_capture_ns);
      if (p != nullptr) p->Publish(stamped);
      if (d != nullptr) d->Publish(stamped);
    });
  }

  std::unique_ptr<icub_can::BoardServer> server;
  std::set<std::string> served_groups;
  if (!buses.empty()) {
    // The paced world steps itself: the boards only read it and drive its groups.
    icub_can::BoardServerOptions server_options;
    server_options.step_world = false;
    server_options.wake_period_s = options.wake_ms * 1e-3;
    server = std::make_unique<icub_can::BoardServer>(buses, robot.get(), icub_can::OpenBoardSocket,
                                                     server_options);
    for (const auto& bus : buses) {
      std::string addresses;
      for (int a : icub_can::UsedAddresses(bus)) addresses += fmt::format(" {}", a);
      std::string groups;
      for (const auto& [name, group] : bus.groups) {
        groups += (groups.empty() ? "" : ", ") + name;
        served_groups.insert(name);
      }
      fmt::print("serving boards{} ({}) on {}\n", addresses, groups, bus.interface);
    }
  }
  HoldPose(*robot, served_groups);  // what no board drives holds its pose

  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  struct sigaction ball_sa {};
  ball_sa.sa_handler = OnBallSignal;
  sigemptyset(&ball_sa.sa_mask);
  sigaction(SIGUSR1, &ball_sa, nullptr);
  sigaction(SIGUSR2, &ball_sa, nullptr);
  simulation->Start();
  std::atomic<bool> stop_boards{false};
  std::thread boards;
  if (server) {
    // The boards are the robot's hardware: on a loaded machine (or in user-mode Linux, one
    // CPU for everything) a boards' thread held up past the host's silence window looks
    // like a silent board. SCHED_FIFO keeps it punctual where it is permitted.
    boards = std::thread([&] {
      if (options.rt_priority > 0) {
        sched_param param{};
        param.sched_priority = options.rt_priority;
        if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e != 0) {
          fmt::print(stderr,
                     "warning: the boards' thread stays at normal priority (SCHED_FIFO {} "
                     "refused: {}; needs root, CAP_SYS_NICE or an rtprio limit)\n",
                     options.rt_priority, std::strerror(e));
        }
      }
      server->Run(&stop_boards);
    });
  }
  fmt::print("scenario '{}' in real time{}; Ctrl-C stops\n", scenario.name,
             options.duration_given ? fmt::format(" for {} s", options.duration_s) : "");
  std::fflush(stdout);

  const std::int64_t wall0 = rt::MonotonicNanos();
  const auto duration_ns = static_cast<std::int64_t>(options.duration_s * 1e9);
  while (!g_stop.load() && simulation->healthy() &&
         !(options.duration_given && rt::MonotonicNanos() - wall0 >= duration_ns)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (const int ball = g_ball_request.exchange(0); ball != 0 && scenario.ball.enabled) {
      const bool aside = ball == 1;
      const Eigen::Vector3d to =
          aside ? sim::Simulation::BallAside(scenario) : sim::Simulation::BallHome(scenario);
      const sim::Simulation::BallMove move = simulation->MoveBall(to, std::chrono::seconds(1));
      fmt::print(
          "ball {}{}: [{:.3f}, {:.3f}, {:.3f}] m\n", aside ? "aside" : "back",
          move == sim::Simulation::BallMove::kMoved ? "" : fmt::format(" {}", ToString(move)),
          to.x(), to.y(), to.z());
      std::fflush(stdout);
    }
  }
  stop_boards.store(true, std::memory_order_release);
  if (boards.joinable()) boards.join();
  simulation->Stop();
  simulation->SetFrameCallback(nullptr);
  if (!simulation->healthy()) throw ExitError{1, simulation->failure()};
  fmt::print("{:.3f} s simulated (worst lag {:.1f} ms)",
             static_cast<double>(simulation->now_ns()) * 1e-9,
             static_cast<double>(simulation->max_lag_ns()) * 1e-6);
  if (publisher) fmt::print(", {} stereo pairs published", publisher->published());
  if (dds_publisher) fmt::print(", {} stereo pairs on DDS", dds_publisher->published());
  if (server) {
    const auto s = server->stats();
    fmt::print(", boards: {} ticks ({} late, {} skipped), {} frames in, {} out", s.ticks,
               s.late_ticks, s.skipped_ticks, s.frames_in, s.frames_out);
  }
  fmt::print("\n");
  return 0;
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
  CLI::Option* duration =
      verb->add_option(
              "--duration", options->duration_s,
              "Simulated seconds to run (with --can/--shm/--dds: wall-clock seconds; without "
              "it they run until SIGINT/SIGTERM; SIGUSR1 then takes the ball aside, "
              "SIGUSR2 puts it back)")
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
  verb->add_option("--can", options->can,
                   "Serve the virtual iCub boards of --can-config's buses on these CAN "
                   "interfaces (IFACE[,IFACE2]), the world paced to the wall clock");
  verb->add_option("--can-config", options->can_config,
                   "The boards' buses: a config with the can backend's options")
      ->check(CLI::ExistingFile);
  verb->add_option("--shm", options->shm,
                   "Publish the stereo pairs to this shared-memory ring ('/NAME'), read by the "
                   "`shm` camera backend");
  verb->add_flag("--dds", options->dds,
                 "Publish the stereo pairs as sensor_msgs/Image topics (rgb8) on DDS, read by "
                 "the `dds` camera backend; on loopback only (no multicast, 127.0.0.1 the peer)");
  verb->add_option("--dds-domain", options->dds_domain,
                   "With --dds: the DDS domain (ROS_DOMAIN_ID)")
      ->check(CLI::Range(0, 232));
  verb->add_option("--dds-prefix", options->dds_prefix,
                   "With --dds: the topics are PREFIX/left/image_raw and PREFIX/right/image_raw")
      ->default_val("cubreach");
  verb->add_option("--dds-max-rate", options->dds_max_rate_hz,
                   "With --dds: pairs per second at most (0: every rendered pair)")
      ->check(CLI::Range(0.0, 1000.0))
      ->default_val(0.0);
  verb->add_option("--rt-priority", options->rt_priority,
                   "With --can: SCHED_FIFO priority of the boards' thread (0: normal)")
      ->check(CLI::Range(0, 99));
  verb->add_option("--wake-ms", options->wake_ms,
                   "With --can: how often the boards' 1 ms ticks are run [ms] (fewer wake-ups "
                   "where system calls are dear)")
      ->check(CLI::Range(1.0, 20.0))
      ->default_val(1.0);
  verb->callback([options, duration] {
    if (options->serving()) {
      options->duration_given = duration->count() > 0;
      if (!options->record.empty() || !options->snapshot.empty()) {
        throw ExitError{2, "--record and --snapshot are not available with --can/--shm/--dds"};
      }
      const int code = ServeRobot(*options);
      if (code != 0) throw ExitError{code, ""};
      return;
    }
    SimClients clients{[](sim::SimRobot& robot) { HoldPose(robot); }};
    const int code = RunSimulation(*options, clients);
    if (code != 0) throw ExitError{code, ""};
  });
}

}  // namespace cubreach::cli
