#pragma once

// Test rig for the CAN tests: a world (fake joint groups, or any hal::Robot), virtual boards
// serving it, and the `can` backend talking to them, over vcan (RawSocket) or the in-process
// MemoryBus.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/config_schema.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/icub_can/virtual_board_server.h"
#include "drivers/socketcan/memory_bus.h"
#include "drivers/socketcan/raw_socket.h"
#include "hal/fake/fake_robot.h"
#include "tests/support/build_paths.h"

namespace cubreach::icub_can::can_testing {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

enum class Transport { kVcan, kMemory };

inline std::vector<BusConfig> ExampleBuses() {
  const auto root = config::ParseYamlFile(std::filesystem::path(CUBREACH_SOURCE_DIR) / "config" /
                                          "can" / "vcan-right-arm-head.yaml");
  config::Section options;
  options.node = root["robot"]["options"];
  options.file = "vcan-right-arm-head.yaml";
  options.key = "robot.options";
  std::vector<BusConfig> buses = config::LoadSection<CanBackendOptions>(options).buses;
  // A window of 40 broadcast periods (200 ms) instead of 3: these tests are about other
  // things, and under user-mode Linux on a loaded machine the emulated boards' 5 ms rhythm
  // can slip by more than 15 ms. ASilencedBoardIsDetectedWithinItsWindow uses the default.
  // Likewise a second, not 100 ms, for a mode change's STATUS: CI once saw Enable() time out
  // while other tests loaded both cores.
  for (BusConfig& bus : buses) {
    bus.silence_periods = 40;
    bus.status_timeout_s = 1.0;
  }
  return buses;
}

inline hal::fake::FakeRobotOptions WorldFor(const std::vector<BusConfig>& buses) {
  hal::fake::FakeRobotOptions o;
  o.groups.clear();
  o.cameras = false;
  for (const BusConfig& bus : buses) {
    for (const auto& [name, group] : bus.groups) {
      hal::fake::FakeGroupOptions g;
      g.num_joints = static_cast<int>(group.joints.size());
      g.min_position = 1e9;
      g.max_position = -1e9;
      g.max_velocity = 0;
      for (const JointConfig& j : group.joints) {
        g.min_position = std::min(g.min_position, j.min_deg * kRadPerDeg);
        g.max_position = std::max(g.max_position, j.max_deg * kRadPerDeg);
        g.max_velocity = std::max(g.max_velocity, j.max_velocity_deg_s * kRadPerDeg);
      }
      o.groups[name] = g;
    }
  }
  return o;
}

/// World + boards + host, on one transport.
class Rig {
 public:
  Rig(Transport transport, std::vector<BusConfig> buses, BoardServerOptions server_options = {},
      bool start_boards = true, std::unique_ptr<hal::Robot> world = nullptr)
      : transport_(transport), buses_(std::move(buses)) {
    world_ = world ? std::move(world) : std::make_unique<hal::fake::FakeRobot>(WorldFor(buses_));
    server_ = std::make_unique<BoardServer>(buses_, world_.get(), BoardFactory(), server_options);
    if (start_boards) server_->Start();
  }
  ~Rig() {
    robot_.reset();
    server_->Stop();
  }

  CanRobot& Host() {
    if (!robot_) robot_ = std::make_unique<CanRobot>(CanBackendOptions{buses_}, HostFactory());
    return *robot_;
  }
  void ResetHost() { robot_.reset(); }
  BoardServer& boards() { return *server_; }
  hal::Robot& world() { return *world_; }
  const std::vector<BusConfig>& buses() const { return buses_; }

  BusFactory HostFactory() {
    if (transport_ == Transport::kVcan) return OpenSocketCan;
    return [this](const BusConfig& bus) -> std::unique_ptr<socketcan::Bus> {
      return Hub(bus.interface)->Connect();
    };
  }
  BusFactory BoardFactory() {
    if (transport_ == Transport::kVcan) return OpenBoardSocket;
    return [this](const BusConfig& bus) -> std::unique_ptr<socketcan::Bus> {
      socketcan::MemoryBusHub::EndpointOptions o;
      o.error_frames = false;
      return Hub(bus.interface)->Connect(o);
    };
  }
  std::unique_ptr<socketcan::Bus> Tap(const std::string& iface) {
    if (transport_ == Transport::kVcan) {
      socketcan::SocketOptions o;
      o.interface = iface;
      return std::make_unique<socketcan::RawSocket>(o);
    }
    return Hub(iface)->Connect();
  }

 private:
  std::shared_ptr<socketcan::MemoryBusHub> Hub(const std::string& iface) {
    auto& hub = hubs_[iface];
    if (!hub) hub = std::make_shared<socketcan::MemoryBusHub>(iface);
    return hub;
  }

  Transport transport_;
  std::vector<BusConfig> buses_;
  std::map<std::string, std::shared_ptr<socketcan::MemoryBusHub>> hubs_;
  std::unique_ptr<hal::Robot> world_;
  std::unique_ptr<BoardServer> server_;
  std::unique_ptr<CanRobot> robot_;
};

/// Runs `body(t)` every `period` for `duration`, at absolute times.
template <typename Body>
void Every(std::chrono::milliseconds period, std::chrono::milliseconds duration, Body body) {
  const auto start = Clock::now();
  auto next = start;
  while (next - start < duration) {
    body(std::chrono::duration<double>(next - start).count());
    next += period;
    std::this_thread::sleep_until(next);
  }
}

/// Polls `done` every millisecond until it holds or `timeout` has passed; returns whether it
/// held. The tests wait for an effect this way, never for a fixed time that a busy machine can
/// outlast.
template <typename Predicate>
bool Eventually(Predicate done, std::chrono::milliseconds timeout = 5000ms) {
  const auto deadline = Clock::now() + timeout;
  while (!done()) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

inline hal::JointState ReadAll(hal::JointGroup* g) {
  hal::JointState s;
  s.Resize(g->num_joints());
  g->Read(&s);
  return s;
}

inline double Center(const hal::JointLimits& l) { return 0.5 * (l.min_position + l.max_position); }

/// What `tap` received since it was last drained, decoded (the frames that do not decode are
/// left out), oldest first.
inline std::vector<Message> DrainMessages(socketcan::Bus& tap) {
  std::vector<Message> messages;
  std::array<Frame, 64> batch;
  while (std::size_t k = tap.Receive(batch)) {
    for (std::size_t i = 0; i < k; ++i) {
      const Decoded d = Decode(batch[i]);
      if (d.ok()) messages.push_back(d.message);
    }
  }
  return messages;
}

}  // namespace cubreach::icub_can::can_testing
