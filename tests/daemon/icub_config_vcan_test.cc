// config/icub.yaml, the robot PC's own config, drives babble -> train -> reach through the
// simulator's virtual boards over real vcan (run through tests/vcan/run-in-uml.sh with vcan0,
// vcan1 and vcan2). `cubreach sim --can vcan0,vcan1,vcan2 --can-config FILE` serves the boards of
// the very file cubreachd runs: three buses and 13 boards (head and torso, left arm, right arm)
// with the robot's own addresses, encoder factors, zeros, limits and PIDs, in front of the ODE
// world with both arms. The file is config/icub.yaml with only what this machine cannot have
// changed, each change said where it is made; everything else (limits, safety's safe state,
// controller, workspace guard, babbling, activities, vision) is the robot's.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/daemon/operator_session.h"
#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

const fs::path kSource{CUBREACH_SOURCE_DIR};

TEST(IcubConfigVcan, BabblesTrainsAndReachesThroughTheBoardsOfTheRobotsOwnConfig) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each line as printed: a timeout keeps the story
  const fs::path dir = test_support::FreshTempDir("icubvcan", "robot-pc");
  const fs::path socket = dir / "ctl.sock";
  const std::string shm = "/cubreach-icubvcan-" + std::to_string(::getpid());
  const fs::path config = dir / "icub.yaml";
  {
    std::string text =
        Edited(test_support::ReadText(kSource / "config" / "icub.yaml"),
               {// Virtual buses, never the robot's: on a host with a real can0, run-in-uml.sh would
                // bring up and use that one.
                {"- interface: can0 ", "- interface: vcan0 "},
                {"- interface: can1 ", "- interface: vcan1 "},
                {"- interface: can2 ", "- interface: vcan2 "},
                // 15 Hz frames on the guest's one emulated CPU (below), whose stalls (see the
                // boards' silence) held one frame 0.251 s: six frames, not three 30 Hz ones.
                {"max_vision_age_s: 0.1 ", "max_vision_age_s: 0.4 "},
                // The loop's timing is bench/daemon's subject: while babbling, user-mode Linux
                // overruns 5 ms cycles in streaks (as in sim_vcan_test.cc).
                {"overrun_streak: 5 ", "overrun_streak: 100"},
                // A short babble (100 poses): the small model of the other vcan test. The file's
                // recipe (up to 60 rules of 10 consequent parameters) is for its 1200 poses.
                {"radius: 0.3 ", "radius: 0.5 "},
                {"epochs: 20 ", "epochs: 8  "},
                {"max_rules: 60 ", "max_rules: 6  "},
                // The test's own socket.
                {"socket: /run/cubreach/cubreachd.sock", "socket: " + socket.string()}},
               "config/icub.yaml");
    // Its own files: colours, model, dataset, recordings, targets.
    text = ReplacedEverywhere(text, "/var/lib/cubreach/", dir.string() + "/");
    // A board silent for 12 broadcast periods (60 ms) instead of 3: with 13 boards, both arms
    // simulated and the renderer, the whole guest stalls for 15-50 ms at a time while babbling.
    // At 3 periods a board looked silent every few seconds, each fault's cycle waking 15-20 ms
    // after the one before: the loop (SCHED_FIFO 80) held up as long as the boards (90); at 8,
    // 10 times in a run, after stalls of up to 49 ms. The reaction to a truly silent board is
    // sim_vcan_test.cc's subject.
    text = ReplacedEverywhere(text, "silence_periods: 3", "silence_periods: 12");
    // The simulator's eyes from its shared-memory ring instead of /dev/video0 and 1: the
    // whole `cameras` section replaced.
    const std::size_t cameras = text.find("\ncameras:\n  backend: opencv");
    const std::size_t after = text.find("\nvision:\n");
    ASSERT_NE(cameras, std::string::npos) << "config/icub.yaml has no opencv cameras";
    ASSERT_NE(after, std::string::npos);
    ASSERT_LT(cameras, after) << "config/icub.yaml: vision no longer follows cameras";
    text.replace(cameras, after - cameras,
                 "\ncameras:\n  backend: shm\n  options: {name: " + shm + "}\n");
    ASSERT_FALSE(HasFailure());
    std::ofstream(config) << text;
  }
  {
    std::string out, err;  // the colour database, as the bring-up script makes it
    ASSERT_EQ(test_support::Run({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours", &out, &err, {}, 180s),
              0)
        << out << err;
    ASSERT_TRUE(fs::exists(dir / "colors.yaml")) << out;
  }
  app::RegisterBackends();
  ASSERT_NO_THROW((void)app::LoadDaemonConfig(config));
  // The scenario of the bring-up, with the left arm and the eyes at 15 frames a second (the
  // guest is one emulated CPU for the renderer, 13 boards, the daemon and its vision). The
  // boards stand for hardware of their own: their thread at SCHED_FIFO 90, above the daemon's
  // loop (config/icub.yaml's 80). Below it, as in the other vcan tests (70 under 60), the loop's
  // cycles (up to 8 ms here: every CAN frame a system call that user-mode Linux emulates) held
  // the boards' broadcasts past their 15 ms silence bound six times in 3 s of holding.
  const fs::path scenario = dir / "scenario.yaml";
  std::ofstream(scenario) << test_support::ReadText(kSource /
                                                    "config/scenarios/ball-fixed-on-table.yaml")
                          << "robot: {left_arm: true}\n"
                          << "cameras: {width: 320, height: 240, rate_hz: 15, noise_stddev: 0}\n";
  test_support::Process sim({CUBREACH_EXE, "sim", "--scenario", scenario.string(), "--can",
                             "vcan0,vcan1,vcan2", "--can-config", config.string(), "--shm", shm,
                             "--duration", "1200", "--rt-priority", "90", "--wake-ms", "5"},
                            dir / "sim");
  ASSERT_TRUE(WaitFor(90s, [&] { return sim.out().find("Ctrl-C stops") != std::string::npos; }))
      << sim.out() << sim.err();
  EXPECT_NE(sim.out().find("serving boards 1 2 3 5 6 (head, torso) on vcan0"), std::string::npos)
      << sim.out();
  EXPECT_NE(sim.out().find("serving boards 1 2 3 4 (left_arm) on vcan1"), std::string::npos)
      << sim.out();
  EXPECT_NE(sim.out().find("serving boards 1 2 3 4 (right_arm) on vcan2"), std::string::npos)
      << sim.out();

  OperatorSession session(socket, &sim);
  ASSERT_TRUE(session.MoveBall(SIGUSR1, "ball aside: ")) << sim.out() << sim.err();
  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(session.WaitUntilEnabled(4, 180s)) << session.status().dump() << "\n"
                                                 << daemon.err() << "\n"
                                                 << sim.err();
  ASSERT_TRUE(session.HoldSteadily()) << session.status().dump() << daemon.err();
  {
    // The robot's caps, not the simulator's: half its 60 deg/s.
    const json& tunables = session.status()["tunables"];
    EXPECT_EQ(tunables["limits"]["max_velocity_deg_s"], 30.0) << tunables.dump();
    EXPECT_EQ(tunables["safety"]["safe_state"], "hold") << tunables.dump();
  }

  BabbleTrainAndReach(session, config, dir / "babble.dat", 100, daemon);
  if (HasFatalFailure()) return;
  std::printf("stall faults: %d\n", session.stall_faults());
  RecordProperty("stall_faults", std::to_string(session.stall_faults()));
  EXPECT_LE(session.stall_faults(), kStallFaultBudget);

  // Every group still enabled, in position mode, without a fault: the left arm held all along.
  for (const json& g : session.Status()["groups"]) {
    EXPECT_TRUE(g["enabled"].get<bool>()) << g.dump();
    EXPECT_EQ(g["faults"], "none") << g.dump();
    EXPECT_EQ(g["mode"], "position") << g.dump();
  }
  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
  sim.Signal(SIGINT);
  EXPECT_EQ(sim.Wait(20s), 0) << sim.err();
  ::shm_unlink(shm.c_str());
}

}  // namespace
}  // namespace cubreach::daemon
