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
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "apps/cubreachd/control_socket.h"
#include "drivers/dds_camera/dds_stereo_camera.h"
#include "tests/support/build_paths.h"
#include "tests/support/daemon_status.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

// A domain no other test process uses meanwhile (tests/support/dds_loopback.h).
int Domain() {
  return test_support::LockDdsDomain();
}

using test_support::StatusUntil;

// The simulator serving its eyes in `domain`, and cubreachd taking them with the dds cameras
// (its config gets `extra` at the end).
class DaemonDdsCamera : public ::testing::Test {
 protected:
  void StartBoth(const std::string& name, int domain, const std::string& extra) {
    dir_ = test_support::FreshTempDir("dds", name);
    const fs::path source = CUBREACH_SOURCE_DIR;
    test_support::Process colours({CUBREACH_EXE, "demo", "--colours-only", "--out", dir_.string()},
                                  dir_ / "colours");
    ASSERT_EQ(colours.Wait(180s), 0) << colours.err();
    ASSERT_TRUE(fs::exists(dir_ / "colors.yaml"));
    sim_ = std::make_unique<test_support::Process>(
        std::vector<std::string>{CUBREACH_EXE, "sim", "--scenario",
                                 (source / "config/scenarios/default.yaml").string(), "--dds",
                                 "--dds-domain", std::to_string(domain)},
        dir_ / "sim");
    ASSERT_TRUE(sim_->started());
    socket_ = dir_ / "ctl.sock";
    const fs::path config = dir_ / "cubreachd.yaml";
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
        "model:\n  dataset: {}\n{}",
        socket_.string(), (dir_ / "recordings").string(), domain, (dir_ / "colors.yaml").string(),
        (dir_ / "babble.dat").string(), extra);
    daemon_ = std::make_unique<test_support::Process>(
        std::vector<std::string>{CUBREACHD_EXE, "--config", config.string()}, dir_ / "cubreachd");
    ASSERT_TRUE(daemon_->started());
  }

  void TearDown() override {
    if (daemon_) {
      daemon_->Signal(SIGTERM);
      EXPECT_EQ(daemon_->Wait(30s), 0) << daemon_->err();
    }
    if (sim_) {
      sim_->Signal(SIGTERM);
      EXPECT_EQ(sim_->Wait(20s), 0) << sim_->err();
    }
  }

  fs::path dir_, socket_;
  std::unique_ptr<test_support::Process> sim_, daemon_;
};

TEST_F(DaemonDdsCamera, CubreachdSeesTheSimulatorsBallThroughTheDdsCameras) {
  ASSERT_NO_FATAL_FAILURE(StartBoth("daemon-camera", Domain(), ""));
  const fs::path& socket = socket_;
  test_support::Process& daemon = *daemon_;
  test_support::Process& sim = *sim_;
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
}

// With `images` among its topics, cubreachd republishes the pairs its vision thread grabbed
// (here: the simulator's, from another domain) at dds.images_rate_hz; a dds camera here takes
// them, pixel-equal to the simulator's own (the scene is static).
TEST_F(DaemonDdsCamera, ImagesTopicsCarryTheVisionThreadsPairsAtTheirRate) {
  const int sim_domain = Domain();
  const int daemon_domain = Domain();
  ASSERT_NO_FATAL_FAILURE(
      StartBoth("daemon-images", sim_domain,
                fmt::format("dds:\n  enabled: true\n  domain_id: {}\n  topics: [status, images]\n"
                            "  images_rate_hz: 5\n",
                            daemon_domain)));
  dds_camera::DdsCameraOptions direct_options;
  direct_options.domain_id = sim_domain;
  dds_camera::DdsStereoCamera direct(direct_options);
  dds_camera::DdsCameraOptions daemon_options;
  daemon_options.domain_id = daemon_domain;
  dds_camera::DdsStereoCamera through_daemon(daemon_options);

  hal::StereoFrame reference, frame;
  ASSERT_EQ(direct.Grab(&reference, 60'000'000'000), hal::Status::kOk) << sim_->err();
  ASSERT_EQ(through_daemon.Grab(&frame, 60'000'000'000), hal::Status::kOk) << daemon_->err();
  EXPECT_EQ(cv::norm(frame.left, reference.left, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(frame.right, reference.right, cv::NORM_INF), 0);

  // 5 pairs a second at most, though the simulator renders 30.
  int pairs = 0;
  const auto until = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < until) {
    if (through_daemon.Grab(&frame, 100'000'000) == hal::Status::kOk) ++pairs;
  }
  EXPECT_GE(pairs, 10);
  EXPECT_LE(pairs, 17);
  const json s = StatusUntil(socket_, 10s, [](const json&) { return true; });
  ASSERT_TRUE(s.contains("dds")) << s.dump();
  EXPECT_GE(s["dds"]["images"]["published"].get<int>(), pairs) << s["dds"].dump();
  EXPECT_EQ(s["dds"]["images"]["topics"][0], "rt/cubreach/left/image_raw");
  EXPECT_EQ(s["dds"]["images"]["failed"], 0);
}

}  // namespace
}  // namespace cubreach
