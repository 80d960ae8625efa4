// The full reach with the `dds` cameras: `cubreach sim --can vcan0,vcan1 --dds` serves the
// virtual iCub boards and publishes its rendered eyes as sensor_msgs/Image topics (on the
// guest's loopback: the simulator's transport defaults); cubreachd runs
// config/icub-sim-vcan.yaml on the `can` backend with `cameras: {backend: dds}` instead of the
// shm ring, and babbles, trains, tracks and reaches through the control socket, as
// sim_vcan_test.cc does with the `shm` camera. Inside user-mode Linux
// (tests/vcan/run-in-uml.sh; ctest label vcan, not dds: it takes two minutes of a loaded guest).

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/daemon/operator_session.h"
#include "tests/support/build_paths.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

const fs::path kSource{CUBREACH_SOURCE_DIR};

TEST(SimVcanDds, BabbleTrainTrackAndReachWithTheEyesOverDds) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  const fs::path dir = test_support::FreshTempDir("simvcan", "dds");
  const fs::path socket = dir / "ctl.sock";
  const int domain = test_support::LockDdsDomain();
  const fs::path config = dir / "cubreachd.yaml";
  {
    const std::string text = ReplacedEverywhere(
        Edited(test_support::ReadText(kSource / "config" / "icub-sim-vcan.yaml"),
               {// As sim_vcan_test.cc: the loop at SCHED_FIFO in the guest, overrun streaks
                // of user-mode Linux tolerated, a short training.
                {"realtime:\n  priority: 0\n", "realtime:\n  priority: 60\n"},
                {"\nsafety:\n", "\nsafety:\n  overrun_streak: 100\n"},
                {"\nmodel:\n", "\nmodel:\n  training: {epochs: 8, max_rules: 6, radius: 0.5}\n"},
                // The eyes over DDS instead of the shm ring.
                {"  backend: shm\n  options: {name: /cubreach-sim}\n",
                 "  backend: dds\n  options: {domain_id: " + std::to_string(domain) + "}\n"}},
               "config/icub-sim-vcan.yaml"),
        "runs/sim-vcan/", dir.string() + "/");
    ASSERT_FALSE(HasFailure());
    std::ofstream out(config);
    out << text << "\ncontrol:\n  socket: " << socket.string()
        << "\nrecording:\n  dir: " << (dir / "recordings").string() << "\n";
  }
  {
    std::string out, err;
    ASSERT_EQ(test_support::Run({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours", &out, &err, {}, 120s),
              0)
        << out << err;
  }
  // sim_vcan_test.cc's scenario: 15 frames a second for the guest's one CPU.
  const fs::path scenario = dir / "ball-fixed-on-table-15hz.yaml";
  {
    std::ofstream out(scenario);
    out << test_support::ReadText(kSource / "config/scenarios/ball-fixed-on-table.yaml")
        << "cameras: {width: 320, height: 240, rate_hz: 15, noise_stddev: 0}\n";
  }
  test_support::Process sim(
      {CUBREACH_EXE, "sim", "--scenario", scenario.string(), "--can", "vcan0,vcan1", "--can-config",
       (kSource / "config/can/vcan-right-arm-head.yaml").string(), "--dds", "--dds-domain",
       std::to_string(domain), "--duration", "900", "--rt-priority", "70", "--wake-ms", "5"},
      dir / "sim");
  ASSERT_TRUE(WaitFor(60s, [&] { return sim.out().find("Ctrl-C stops") != std::string::npos; }))
      << sim.out() << sim.err();
  EXPECT_NE(sim.out().find("publishing the stereo pairs to DDS domain"), std::string::npos)
      << sim.out();
  OperatorSession session(socket, &sim);
  ASSERT_TRUE(session.MoveBall(SIGUSR1, "ball aside: ")) << sim.out() << sim.err();

  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(session.WaitUntilEnabled(3, 180s)) << session.status().dump() << "\n"
                                                 << daemon.err() << "\n"
                                                 << sim.err();
  {
    std::string out, err;
    int code = -1;
    for (int attempt = 0; attempt < 20 && code != 0; ++attempt) {
      if (attempt > 0) std::this_thread::sleep_for(250ms);
      code = test_support::Run({CUBREACH_EXE, "ctl", "--socket", socket.string(), "hold"},
                               dir / "hold", &out, &err, {}, 30s);
    }
    ASSERT_EQ(code, 0) << out << err;
  }
  ASSERT_TRUE(session.HoldSteadily()) << session.status().dump();
  json status = session.status();
  EXPECT_EQ(status["activity"]["cameras"], "dds") << status.dump();

  BabbleTrainAndReach(session, config, dir / "babble.dat", 100, daemon);
  if (HasFatalFailure()) return;
  status = session.Status();
  EXPECT_GT(status["activity"]["vision"]["frames"].get<int>(), 100) << status.dump();
  ASSERT_TRUE(status["activity"]["vision_age_s"].is_number()) << status.dump();
  EXPECT_LT(status["activity"]["vision_age_s"].get<double>(), 0.5) << status.dump();
  std::printf("vision: %d frames over DDS, age %.3f s\n",
              status["activity"]["vision"]["frames"].get<int>(),
              status["activity"]["vision_age_s"].get<double>());

  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(30s), 0) << daemon.err();
  sim.Signal(SIGTERM);
  EXPECT_EQ(sim.Wait(30s), 0) << sim.err();
}

}  // namespace
}  // namespace cubreach::daemon
