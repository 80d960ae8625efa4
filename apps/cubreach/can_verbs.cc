// `cubreach can ...`: virtual iCub boards on CAN interfaces, and tools to look at a bus.
//
//   cubreach can serve-boards --config config/can/vcan-right-arm-head.yaml [--world FILE]
//                             [--latency-ms X] [--drop SHARE] [--corrupt SHARE]
//                             [--silence IFACE:BOARD]... [--fault IFACE:BOARD:AXIS:FLAGS]...
//                             [--faults SCENARIO.yaml] [--duration S]
//   cubreach can dump --iface vcan0 [--count N] [--duration S] [--log FILE]
//   cubreach can discover --iface vcan0
//   cubreach can load --config FILE

#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/verbs.h"
#include "core/config_schema.h"
#include "drivers/icub_can/bus_load.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/icub_can/describe.h"
#include "drivers/icub_can/discovery.h"
#include "drivers/icub_can/virtual_board_server.h"
#include "drivers/socketcan/candump_log.h"
#include "drivers/socketcan/raw_socket.h"
#include "drivers/socketcan/recorder.h"
#include "hal/backend_registry.h"
#include "hal/fake/fake_robot.h"
#include "rt/clock.h"

namespace cubreach::cli {

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

void CatchSignals() {
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace

std::vector<icub_can::BusConfig> LoadCanBuses(const std::string& file) {
  const YAML::Node root = config::ParseYamlFile(file);
  config::Section section;
  section.file = file;
  if (root.IsMap() && root["robot"].IsDefined()) {
    config::Section robot{root["robot"], file, "robot"};
    const hal::BackendSelection selection = config::LoadSection<hal::BackendSelection>(robot);
    if (selection.backend != "can" && selection.backend != "replay") {
      config::Context ctx(file, "robot");
      ctx.Push("backend");
      ctx.Fail(root["robot"]["backend"],
               fmt::format("expected the can (or replay) backend to serve its boards, got '{}'",
                           selection.backend));
    }
    section = selection.options;
  } else {
    section.node = root;
  }
  auto options = config::LoadSection<icub_can::CanBackendOptions>(section);
  icub_can::CheckBuses(options.buses, section);
  return options.buses;
}

namespace {

/// Fake joint groups shaped like the configured ones (count, limit envelope, speed).
hal::fake::FakeRobotOptions FakeWorldFor(const std::vector<icub_can::BusConfig>& buses) {
  hal::fake::FakeRobotOptions o;
  o.groups.clear();
  o.cameras = false;
  for (const auto& bus : buses) {
    for (const auto& [name, group] : bus.groups) {
      hal::fake::FakeGroupOptions g;
      g.num_joints = static_cast<int>(group.joints.size());
      g.min_position = 1e9;
      g.max_position = -1e9;
      g.max_velocity = 0;
      for (const auto& j : group.joints) {
        g.min_position = std::min(g.min_position, j.min_deg * icub_can::kRadPerDeg);
        g.max_position = std::max(g.max_position, j.max_deg * icub_can::kRadPerDeg);
        g.max_velocity = std::max(g.max_velocity, j.max_velocity_deg_s * icub_can::kRadPerDeg);
      }
      o.groups[name] = g;
    }
  }
  return o;
}

std::vector<std::string> Split(const std::string& text, char sep) {
  std::vector<std::string> parts;
  std::string part;
  for (char c : text) {
    if (c == sep) {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(part);
  return parts;
}

int ParseInt(const std::string& text, const std::string& what) {
  try {
    std::size_t used = 0;
    const int v = std::stoi(text, &used, 0);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  throw ExitError{2, fmt::format("{}: '{}' is not a number", what, text)};
}

void PrintStats(const icub_can::BoardServer& server) {
  const auto s = server.stats();
  fmt::print("boards: {} ticks ({} late, {} skipped), {} frames in, {} out, {} silenced, {} "
             "dropped, {} corrupted, {} delayed, {} send failures\n",
             s.ticks, s.late_ticks, s.skipped_ticks, s.frames_in, s.frames_out, s.silenced,
             s.dropped, s.corrupted, s.delayed, s.send_failures);
  std::fflush(stdout);
}

struct ServeOptions {
  std::string config;
  std::string world;
  double wake_ms{1.0};
  double latency_ms{0.0};
  double drop{0.0};
  double corrupt{0.0};
  std::vector<std::string> silence;
  std::vector<std::string> faults;
  std::string scenario;
  double duration_s{0.0};
  double stats_every_s{0.0};
};

void ServeBoards(const ServeOptions& o) {
  app::RegisterBackends();
  const std::vector<icub_can::BusConfig> buses = LoadCanBuses(o.config);
  std::unique_ptr<hal::Robot> world;
  if (o.world.empty()) {
    world = std::make_unique<hal::fake::FakeRobot>(FakeWorldFor(buses));
  } else {
    world = hal::Robots().Create(app::LoadDaemonConfig(o.world).robot);
  }
  icub_can::BoardServerOptions options;
  options.wake_period_s = o.wake_ms * 1e-3;
  if (!o.scenario.empty()) options.faults = config::LoadFile<icub_can::FaultScenario>(o.scenario);
  icub_can::BoardServer server(buses, world.get(), icub_can::OpenBoardSocket, options);
  server.SetLatency(o.latency_ms * 1e-3);
  server.SetDropShare(o.drop);
  server.SetCorruptShare(o.corrupt);
  for (const std::string& s : o.silence) {
    const auto p = Split(s, ':');
    if (p.size() != 2) throw ExitError{2, fmt::format("--silence {}: expected IFACE:BOARD", s)};
    server.SilenceBoard(p[0], ParseInt(p[1], "--silence board"), true);
  }
  for (const std::string& f : o.faults) {
    const auto p = Split(f, ':');
    if (p.size() != 4) throw ExitError{2, fmt::format("--fault {}: expected IFACE:BOARD:AXIS:FLAGS", f)};
    server.SetFaultFlags(p[0], ParseInt(p[1], "--fault board"), ParseInt(p[2], "--fault axis"),
                         static_cast<std::uint8_t>(ParseInt(p[3], "--fault flags")));
  }
  for (const auto& bus : buses) {
    std::string addresses;
    for (int a : icub_can::UsedAddresses(bus)) addresses += fmt::format(" {}", a);
    fmt::print("serving boards{} on {} ({})\n", addresses, bus.interface,
               icub_can::EstimateBusLoad(bus).Describe());
  }
  fmt::print("in front of the {} world; Ctrl-C stops\n", world->backend());
  std::fflush(stdout);
  CatchSignals();
  server.Start();
  const auto start = std::chrono::steady_clock::now();
  auto last_stats = start;
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    if (o.duration_s > 0 && now - start >= std::chrono::duration<double>(o.duration_s)) break;
    if (o.stats_every_s > 0 && now - last_stats >= std::chrono::duration<double>(o.stats_every_s)) {
      PrintStats(server);
      last_stats = now;
    }
  }
  server.Stop();
  PrintStats(server);
}

struct DumpOptions {
  std::string iface{"vcan0"};
  std::size_t count{0};
  double duration_s{0.0};
  std::string log;
  bool quiet{false};
};

void Dump(const DumpOptions& o) {
  socketcan::SocketOptions so;
  so.interface = o.iface;
  socketcan::RawSocket socket(so);
  std::unique_ptr<socketcan::CandumpRecorder> recorder;
  if (!o.log.empty()) recorder = std::make_unique<socketcan::CandumpRecorder>(o.log, o.iface);
  CatchSignals();
  std::array<socketcan::Frame, 64> batch;
  std::size_t seen = 0, malformed = 0;
  std::map<std::uint32_t, std::size_t> per_id;
  const std::int64_t start = rt::MonotonicNanos();
  while (!g_stop.load() && (o.count == 0 || seen < o.count)) {
    if (o.duration_s > 0 && rt::MonotonicNanos() - start > static_cast<std::int64_t>(o.duration_s * 1e9)) break;
    if (!socket.WaitReadable(100'000'000)) continue;
    const std::size_t n = socket.Receive(batch);
    for (std::size_t i = 0; i < n && (o.count == 0 || seen < o.count); ++i, ++seen) {
      const socketcan::Frame& f = batch[i];
      if (recorder) recorder->Record(f);
      ++per_id[f.id];
      const icub_can::Decoded d = icub_can::Decode(f);
      if (!f.error() && !d.ok() && d.error != icub_can::DecodeError::kUnsupported) ++malformed;
      if (!o.quiet) {
        fmt::print("{}  {}\n", socketcan::FormatCandumpLine(f, o.iface), icub_can::Describe(f));
      }
    }
  }
  if (recorder) recorder->Close();
  const double seconds = static_cast<double>(rt::MonotonicNanos() - start) * 1e-9;
  const socketcan::BusStats s = socket.stats();
  fmt::print("{} frames in {:.2f} s ({} malformed); kernel drops {}; error frames {}, controller "
             "{}\n",
             seen, seconds, malformed, s.rx_overflow_drops, s.rx_error_frames,
             socketcan::ToString(socket.state().controller));
  for (const auto& [id, n] : per_id) {
    fmt::print("  {:03X}: {} ({:.1f}/s)\n", id & 0x1FFFFFFF, n, n / std::max(seconds, 1e-9));
  }
}

}  // namespace

void AddCanVerbs(CLI::App* app) {
  CLI::App* can = app->add_subcommand("can", "Virtual iCub boards on CAN interfaces; bus tools");
  can->require_subcommand(1);

  auto serve = std::make_shared<ServeOptions>();
  CLI::App* s = can->add_subcommand(
      "serve-boards",
      "Serve the configured iCub boards on their CAN interfaces, in front of fake joint groups "
      "(or the world --world selects), with optional fault injection");
  s->add_option("--config", serve->config, "Config with the can backend's buses (daemon config)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--world", serve->world, "Daemon config whose robot is the world (default: fake)")
      ->check(CLI::ExistingFile);
  s->add_option("--wake-ms", serve->wake_ms, "How often the boards' 1 ms ticks are run [ms]")
      ->check(CLI::Range(1.0, 20.0));
  s->add_option("--latency-ms", serve->latency_ms, "Delay every board frame [ms]")->check(CLI::Range(0.0, 10000.0));
  s->add_option("--drop", serve->drop, "Share of board frames lost")->check(CLI::Range(0.0, 1.0));
  s->add_option("--corrupt", serve->corrupt, "Share of board frames damaged")->check(CLI::Range(0.0, 1.0));
  s->add_option("--silence", serve->silence, "IFACE:BOARD that never transmits");
  s->add_option("--fault", serve->faults, "IFACE:BOARD:AXIS:FLAGS raised in STATUS (e.g. vcan0:2:1:8)");
  s->add_option("--faults", serve->scenario, "Timed fault scenario (YAML, see config/can/faults-example.yaml)")
      ->check(CLI::ExistingFile);
  s->add_option("--duration", serve->duration_s, "Stop after this long [s] (0: until Ctrl-C)");
  s->add_option("--stats-every", serve->stats_every_s, "Print counters this often [s]");
  s->callback([serve] { ServeBoards(*serve); });

  auto dump = std::make_shared<DumpOptions>();
  CLI::App* d = can->add_subcommand("dump", "Print the frames on a CAN interface, decoded");
  d->add_option("--iface", dump->iface, "Interface")->required();
  d->add_option("--count", dump->count, "Stop after this many frames");
  d->add_option("--duration", dump->duration_s, "Stop after this long [s]");
  d->add_option("--log", dump->log, "Also record them in candump's log format");
  d->add_flag("--quiet", dump->quiet, "Only the summary");
  d->callback([dump] { Dump(*dump); });

  auto iface = std::make_shared<std::string>("vcan0");
  auto timeout = std::make_shared<double>(0.2);
  CLI::App* disc = can->add_subcommand(
      "discover", "List the boards with the bootloader broadcast (it also stops MC4 boards!)");
  disc->add_option("--iface", *iface, "Interface")->required();
  disc->add_option("--timeout", *timeout, "How long to collect answers [s]");
  disc->callback([iface, timeout] {
    socketcan::SocketOptions so;
    so.interface = *iface;
    socketcan::RawSocket socket(so);
    const auto found = icub_can::Discover(&socket, *timeout);
    for (const auto& r : found) {
      fmt::print("board {:2}: {} firmware {}.{} build {}\n", r.from,
                 r.board_type == icub_can::kBoardType4dc   ? "MC4 (4DC)"
                 : r.board_type == icub_can::kBoardTypeBll ? "2BLL"
                                                           : fmt::format("type {}", r.board_type),
                 r.version, r.revision, r.build);
    }
    if (found.empty()) throw ExitError{1, fmt::format("no board answered on {}", *iface)};
  });

  auto config_file = std::make_shared<std::string>();
  CLI::App* load = can->add_subcommand("load", "Traffic of each configured bus against its budget");
  load->add_option("--config", *config_file, "Config with the can backend's buses")
      ->required()
      ->check(CLI::ExistingFile);
  load->callback([config_file] {
    app::RegisterBackends();
    // LoadBuses refuses an over-budget bus with the figures (exit 2, configuration error).
    for (const auto& bus : LoadCanBuses(*config_file)) {
      const auto l = icub_can::EstimateBusLoad(bus);
      fmt::print("{}: {} (budget {:.0f} %)\n", bus.interface, l.Describe(), 100 * bus.max_bus_load);
    }
  });
}

}  // namespace cubreach::cli
