// bench/can_vcan_bench (needs vcan0: tests/vcan/run-in-uml.sh build/bench/can_vcan_bench):
//  1. sustained frames/s through vcan with zero drops, RawSocket to RawSocket, against the
//     real bus's theoretical maximum (about 7,407 worst-case / 9,009 best-case frames/s at
//     1 Mbit/s; goal: at least 10x the worst case, so the driver is never the bottleneck);
//  2. command-to-broadcast latency against the virtual boards (the `can` backend writes a
//     direct-mode set-point; how long until a POSITION broadcast shows the joint moving), and
//     request-to-reply latency (GET_ENCODER_POSITION), beside the transport floor measured in
//     the same run: a plain frame echoed back by another socket on the same vcan.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/config_schema.h"
#include "drivers/icub_can/bus_load.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/icub_can/virtual_board_server.h"
#include "drivers/socketcan/raw_socket.h"
#include "hal/fake/fake_robot.h"
#include "rt/clock.h"
#include "tests/support/build_paths.h"

namespace {

namespace ic = cubreach::icub_can;
namespace sc = cubreach::socketcan;
using cubreach::rt::MonotonicNanos;

sc::SocketOptions On(const std::string& iface, int rcvbuf = 0) {
  sc::SocketOptions o;
  o.interface = iface;
  o.receive_buffer_bytes = rcvbuf;
  o.force_receive_buffer = rcvbuf > 0;
  o.tx_queue_frames = 4096;
  return o;
}

struct Throughput {
  double offered{0}, achieved{0};
  std::uint64_t sent{0}, received{0}, kernel_drops{0}, tx_dropped{0};
  bool zero_drops() const { return received == sent && kernel_drops == 0 && tx_dropped == 0; }
};

// Offers `rate` frames/s (0 = as fast as the socket takes them) for `seconds`.
Throughput Offer(const std::string& iface, double rate, double seconds) {
  sc::RawSocket tx(On(iface));
  sc::RawSocket rx(On(iface, 16 << 20));
  std::atomic<bool> done{false};
  std::uint64_t received = 0;
  std::thread reader([&] {
    std::array<sc::Frame, 1024> batch;
    while (true) {
      const bool readable = rx.WaitReadable(20'000'000);
      // Drain without waiting while full batches come: one system call per 256 frames.
      std::size_t n = 0;
      do {
        n = rx.Receive(batch);
        received += n;
      } while (n == batch.size());
      if (!readable && done.load()) break;
    }
  });
  std::array<sc::Frame, 1024> out;
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i].id = 0x100 + static_cast<std::uint32_t>(i);
    out[i].len = 8;
  }
  const std::int64_t start = MonotonicNanos();
  const std::int64_t end = start + static_cast<std::int64_t>(seconds * 1e9);
  std::uint64_t sent = 0, dropped = 0;
  std::int64_t now = start;
  for (std::uint64_t iteration = 0;; ++iteration) {
    // Unpaced, the clock is read every 16 batches: it is a system call under user-mode Linux.
    if (rate > 0 || iteration % 16 == 0) now = MonotonicNanos();
    if (now >= end) break;
    std::uint64_t due = rate > 0 ? static_cast<std::uint64_t>(rate * (now - start) * 1e-9) : sent + out.size();
    if (due < sent + (rate > 0 ? std::min<std::uint64_t>(out.size(), static_cast<std::uint64_t>(rate / 1000) + 1) : 1)) {
      // Send in batches of up to a millisecond's worth: one system call each.
      std::this_thread::sleep_for(std::chrono::microseconds(500));
      continue;
    }
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(due - sent, out.size()));
    for (std::size_t i = 0; i < n; ++i) out[i].data[0] = static_cast<std::uint8_t>(sent + i);
    const sc::BatchResult r = tx.SendBatch(std::span<const sc::Frame>(out.data(), n));
    sent += r.sent + r.queued;
    dropped += r.dropped + r.errors;
    if (r.queued > 0) {  // the kernel does not take more now: let the queue drain
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      tx.Flush();
    }
  }
  while (tx.stats().tx_queue_depth > 0) {
    tx.Flush();
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  const double elapsed = (MonotonicNanos() - start) * 1e-9;
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  done.store(true);
  reader.join();
  // The kernel's drop counter rides on frames received after the drops: one more carries it.
  sc::Frame last;
  last.id = 0x7FF;
  tx.Send(last);
  std::array<sc::Frame, 64> tail;
  while (rx.WaitReadable(50'000'000) && rx.Receive(tail) > 0) {
  }
  Throughput t;
  t.offered = rate;
  t.sent = sent;
  t.received = received;
  t.kernel_drops = rx.stats().rx_overflow_drops;
  t.tx_dropped = dropped + tx.stats().tx_dropped;
  t.achieved = received / elapsed;
  return t;
}

struct Distribution {
  std::vector<double> ms;
  double Percentile(double q) const {
    if (ms.empty()) return NAN;
    std::vector<double> s = ms;
    std::sort(s.begin(), s.end());
    return s[std::min(s.size() - 1, static_cast<std::size_t>(q * (s.size() - 1) + 0.5))];
  }
  std::string Line(const char* name) const {
    char buf[256];
    std::snprintf(buf, sizeof buf, "%-34s n=%4zu  p50 %7.3f  p90 %7.3f  p99 %7.3f  max %7.3f ms",
                  name, ms.size(), Percentile(0.5), Percentile(0.9), Percentile(0.99),
                  ms.empty() ? NAN : *std::max_element(ms.begin(), ms.end()));
    return buf;
  }
};

Distribution EchoFloor(const std::string& iface, int samples) {
  sc::RawSocket a(On(iface));
  sc::SocketOptions echo_options = On(iface);
  echo_options.filters = {{0x555, 0x7FF, false}};
  sc::RawSocket echo(echo_options);
  std::atomic<bool> stop{false};
  std::thread echoer([&] {
    std::array<sc::Frame, 8> b;
    while (!stop.load()) {
      if (!echo.WaitReadable(20'000'000)) continue;
      const std::size_t n = echo.Receive(b);
      for (std::size_t i = 0; i < n; ++i) {
        sc::Frame back = b[i];
        back.id = 0x556;
        echo.Send(back);
      }
    }
  });
  Distribution d;
  std::array<sc::Frame, 8> b;
  for (int i = 0; i < samples; ++i) {
    sc::Frame f;
    f.id = 0x555;
    f.len = 1;
    f.data[0] = static_cast<std::uint8_t>(i);
    const std::int64_t t0 = MonotonicNanos();
    a.Send(f);
    bool got = false;
    while (!got && MonotonicNanos() - t0 < 500'000'000) {
      if (!a.WaitReadable(100'000'000)) continue;
      const std::size_t n = a.Receive(b);
      for (std::size_t k = 0; k < n; ++k) got |= b[k].id == 0x556 && b[k].data[0] == f.data[0];
    }
    if (got) d.ms.push_back((MonotonicNanos() - t0) * 1e-6);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  stop.store(true);
  echoer.join();
  return d;
}

std::vector<ic::BusConfig> ArmBus(const std::string& iface) {
  const auto root = cubreach::config::ParseYamlFile(std::filesystem::path(CUBREACH_SOURCE_DIR) /
                                                    "config/can/vcan-right-arm-head.yaml");
  cubreach::config::Section s{root["robot"]["options"], "vcan-right-arm-head.yaml", "robot.options"};
  auto buses = cubreach::config::LoadSection<ic::CanBackendOptions>(s).buses;
  buses.resize(1);
  buses[0].interface = iface;
  return buses;
}

cubreach::hal::fake::FakeRobotOptions World(const std::vector<ic::BusConfig>& buses) {
  cubreach::hal::fake::FakeRobotOptions o;
  o.groups.clear();
  o.cameras = false;
  for (const auto& [name, g] : buses[0].groups) {
    cubreach::hal::fake::FakeGroupOptions f;
    f.num_joints = static_cast<int>(g.joints.size());
    f.min_position = -3.0;
    f.max_position = 3.0;
    f.max_velocity = 2.0;
    o.groups[name] = f;
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"CAN throughput and latency through vcan, against the virtual iCub boards"};
  std::string iface = "vcan0";
  double seconds = 1.0;
  int samples = 200;
  double wake_ms = 1.0;
  app.add_option("--iface", iface, "vcan interface");
  app.add_option("--seconds", seconds, "Duration of each throughput step [s]");
  app.add_option("--samples", samples, "Latency samples");
  app.add_option("--wake-ms", wake_ms, "Board server wake period [ms]");
  CLI11_PARSE(app, argc, argv);

  std::printf("== 1. sustained frames/s through %s with zero drops ==\n", iface.c_str());
  const double real_worst = ic::kWorstCaseFramesPerSecond;
  const double real_best = ic::kBitrate / 111.0;
  const Throughput unpaced = Offer(iface, 0, seconds);
  std::printf("unpaced: %.0f frames/s received (%lu sent, %lu received, %lu kernel drops, %lu TX "
              "drops)\n",
              unpaced.achieved, static_cast<unsigned long>(unpaced.sent),
              static_cast<unsigned long>(unpaced.received),
              static_cast<unsigned long>(unpaced.kernel_drops),
              static_cast<unsigned long>(unpaced.tx_dropped));
  double best_zero = unpaced.zero_drops() ? unpaced.achieved : 0;
  for (double rate : {10'000.0, 25'000.0, 50'000.0, 74'074.0, 100'000.0, 150'000.0, 200'000.0,
                      300'000.0, 500'000.0, 800'000.0}) {
    const Throughput t = Offer(iface, rate, seconds);
    std::printf("offered %8.0f/s: received %8.0f/s, drops kernel %lu tx %lu%s\n", rate, t.achieved,
                static_cast<unsigned long>(t.kernel_drops), static_cast<unsigned long>(t.tx_dropped),
                t.zero_drops() ? "  (zero drops)" : "");
    if (t.zero_drops() && t.achieved > best_zero) best_zero = t.achieved;
    if (!t.zero_drops() || t.achieved < 0.9 * rate) break;
  }
  std::printf("sustained with zero drops: %.0f frames/s; real 1 Mbit/s bus: %.0f (worst case) to "
              "%.0f (best case) frames/s; ratio %.1fx / %.1fx (goal >= 10x)\n\n",
              best_zero, real_worst, real_best, best_zero / real_worst, best_zero / real_best);

  std::printf("== 2. latency against the virtual boards (board wake period %.1f ms) ==\n", wake_ms);
  const Distribution floor = EchoFloor(iface, samples);
  const auto buses = ArmBus(iface);
  cubreach::hal::fake::FakeRobot world(World(buses));
  ic::BoardServerOptions so;
  so.wake_period_s = wake_ms * 1e-3;
  ic::BoardServer server(buses, &world, ic::OpenBoardSocket, so);
  server.Start();
  Distribution command_to_broadcast, request_to_reply;
  {
    ic::CanRobot robot(ic::CanBackendOptions{buses});
    ic::HostBus& host = robot.host_bus(0);
    for (int i = 0; i < samples; ++i) {
      const auto t0 = MonotonicNanos();
      if (host.Request(ic::Encode(ic::GetEncoderPosition{{1, 0}}), 0.5)) {
        request_to_reply.ms.push_back((MonotonicNanos() - t0) * 1e-6);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(3));
    }
    auto* arm = robot.joint_group("right_arm");
    arm->SetControlMode(cubreach::hal::ControlMode::kDirect);
    arm->Enable();
    cubreach::hal::JointState s;
    s.Resize(arm->num_joints());
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    arm->Read(&s);
    std::vector<double> command = s.position;
    const auto& j0 = robot.can_group("right_arm")->joint_config(0);
    for (int i = 0; i < samples; ++i) {
      // Wait a random part of the 5 ms broadcast period so that every phase is sampled.
      std::this_thread::sleep_for(std::chrono::microseconds(20'000 + (i * 1237) % 5000));
      arm->Read(&s);
      const std::int32_t before = host.axis(j0).position_ticks;
      command[0] += (i % 2 == 0 ? 0.05 : -0.05);
      const auto t0 = MonotonicNanos();
      arm->WritePositions(command);
      while (MonotonicNanos() - t0 < 200'000'000) {
        arm->Read(&s);
        if (std::abs(host.axis(j0).position_ticks - before) >= 2) {
          command_to_broadcast.ms.push_back((MonotonicNanos() - t0) * 1e-6);
          break;
        }
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    }
  }
  server.Stop();
  std::printf("%s\n", floor.Line("anchor: vcan echo (socket->socket)").c_str());
  std::printf("%s\n", request_to_reply.Line("GET_ENCODER_POSITION -> reply").c_str());
  std::printf("%s\n", command_to_broadcast.Line("set-point -> POSITION moving").c_str());
  std::printf("ratio to the echo floor (p50): request %.1fx, command %.1fx; the firmware itself "
              "needs up to 1 ms (its loop) + 5 ms (broadcast slot)\n",
              request_to_reply.Percentile(0.5) / floor.Percentile(0.5),
              command_to_broadcast.Percentile(0.5) / floor.Percentile(0.5));
  const auto st = server.stats();
  std::printf("board server: %lu ticks, %lu late, %lu skipped\n", static_cast<unsigned long>(st.ticks),
              static_cast<unsigned long>(st.late_ticks), static_cast<unsigned long>(st.skipped_ticks));
  std::printf("(figures from a shared machine, inside user-mode Linux when the host has no vcan, "
              "where a system call costs ~0.2 ms; re-run on a quiet host with vcan for the record)\n");
  return 0;
}
