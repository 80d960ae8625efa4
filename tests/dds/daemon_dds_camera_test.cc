// cubreachd with `cameras: {backend: dds}` sees what `cubreach sim --dds` renders, both as
// processes: the simulator publishes its eyes as sensor_msgs/Image topics on loopback (its
// transport defaults), the daemon (fake joints: right_arm 7, head 6) pairs them in its vision
// thread and detects the ball with the colours `cubreach demo --colours-only` learnt; once its
// fake head is where the simulator's is (babbling holds the head at controller.fixed_head_deg,
// the scenario's head pose), its controller triangulates the ball where the scenario put it.
// `status` says so. A domain of its own per process.

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "apps/cubreachd/control_socket.h"
#include "tests/support/build_paths.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

// Away from the other DDS tests' domains (102 + …) and from 229, 230.
int Domain() {
  return 102 + (static_cast<int>(::getpid()) * 7 + 113) % 120;
}

// `status` until `done` holds or `timeout` passes; the last result.
json StatusUntil(const fs::path& socket, std::chrono::seconds timeout,
                 const std::function<bool(const json&)>& done) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json result;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      const json reply =
          json::parse(daemon::SendRequest(socket, R"({"id":1,"command":"status"})", 10000));
      if (reply.value("ok", false)) {
        result = reply["result"];
        if (done(result)) return result;
      }
    } catch (const std::exception&) {
      // not listening yet
    }
    std::this_thread::sleep_for(100ms);
  }
  return result;
}

TEST(DaemonDdsCamera, CubreachdSeesTheSimulatorsBallThroughTheDdsCameras) {
  const fs::path dir = test_support::FreshTempDir("dds", "daemon-camera");
  const fs::path source = CUBREACH_SOURCE_DIR;
  test_support::Process colours({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours");
  ASSERT_EQ(colours.Wait(180s), 0) << colours.err();
  ASSERT_TRUE(fs::exists(dir / "colors.yaml"));

  const int domain = Domain();
  test_support::Process sim(
      {CUBREACH_EXE, "sim", "--scenario", (source / "config/scenarios/default.yaml").string(),
       "--dds", "--dds-domain", std::to_string(domain)},
      dir / "sim");
  ASSERT_TRUE(sim.started());

  const fs::path socket = dir / "ctl.sock";
  const fs::path config = dir / "cubreachd.yaml";
  std::ofstream(config) << fmt::format(
      "loop:\n  period_s: 0.002\n"
      "realtime:\n  priority: 0\n"
      "robot:\n  backend: fake\n  options:\n    groups:\n"
      "      right_arm: {{num_joints: 7, min_position: -1.5, max_position: 1.5}}\n"
      "      head: {{num_joints: 6, min_position: -1.0, max_position: 1.0}}\n"
      "control:\n  socket: {}\n"
      "recording:\n  dir: {}\n"
      "safety:\n  overrun_streak: 100000\n  max_vision_age_s: 1.0\n"
      "cameras:\n  backend: dds\n  options: {{domain_id: {}, pair_tolerance_s: 0.005}}\n"
      "vision:\n  colors: {}\n  objects:\n"
      "    - {{color: ball, min_likelihood: 0.1, min_area_px: 20}}\n"
      "    - {{color: palm, min_likelihood: 0.1, min_area_px: 6}}\n"
      "    - {{color: back, min_likelihood: 0.1, min_area_px: 6}}\n"
      "    - {{color: fingertips, min_likelihood: 0.1, min_area_px: 6}}\n"
      "    - {{color: thumb_side, min_likelihood: 0.1, min_area_px: 6}}\n"
      "    - {{color: little_side, min_likelihood: 0.1, min_area_px: 6}}\n"
      "controller:\n  fixed_head_deg: [-32.0, 0.0, -16.0, -25.0, 0.0, 11.0]\n"  // default.yaml's
      "  hand_markers_m:\n    - [0.0, 0.0, -0.003]\n    - [-0.01, 0.0, -0.047]\n"
      "    - [0.08, 0.0, -0.042]\n    - [0.0, -0.038, -0.025]\n    - [0.02, 0.034, -0.042]\n"
      "model:\n  dataset: {}\n",
      socket.string(), (dir / "recordings").string(), domain, (dir / "colors.yaml").string(),
      (dir / "babble.dat").string());
  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(daemon.started());

  // The first pairs wait for the simulator's renderer.
  json s = StatusUntil(socket, 90s, [](const json& r) {
    return r.contains("activity") && r["activity"].is_object() &&
           r["activity"]["vision"]["frames"].get<int>() >= 30;
  });
  ASSERT_TRUE(s.contains("activity") && s["activity"].is_object())
      << s.dump() << daemon.err() << sim.err();
  EXPECT_EQ(s["activity"]["cameras"], "dds");
  ASSERT_GE(s["activity"]["vision"]["frames"].get<int>(), 30) << s.dump() << daemon.err();
  EXPECT_EQ(s["activity"]["vision"]["cameras_failed"], false) << s.dump();

  // The head to the scenario's pose (babbling's), and the ball located from there.
  const json babble =
      json::parse(daemon::SendRequest(socket, R"({"id":2,"command":"babble","poses":3})", 10000));
  ASSERT_EQ(babble.value("ok", false), true) << babble.dump();
  s = StatusUntil(socket, 60s, [](const json& r) {
    if (!r["activity"]["ball"].is_object()) return false;
    const json& head = r["activity"]["head_deg"];
    return std::abs(head[0].get<double>() + 32.0) < 0.1 &&
           std::abs(head[5].get<double>() - 11.0) < 0.1;
  });
  const json& activity = s["activity"];
  ASSERT_TRUE(activity["ball"].is_object()) << s.dump() << daemon.err();
  // default.yaml's ball at [0.25, -0.10, 0.59] in the world, the root at [-0.026, 0, 0.5976]:
  // in the root frame (x backwards, y to the right, z up) [-0.276, 0.10, -0.0076].
  const std::array<double, 3> expected{-0.276, 0.10, -0.0076};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(activity["ball"]["p_root_m"][i].get<double>(), expected[i], 0.01)
        << i << ": " << activity["ball"].dump();
  }
  EXPECT_GT(activity["vision"]["frames"].get<int>(), 30);

  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(30s), 0) << daemon.err();
  sim.Signal(SIGTERM);
  EXPECT_EQ(sim.Wait(20s), 0) << sim.err();
}

}  // namespace
}  // namespace cubreach
