// The simulated robot PC end to end, through real vcan (run through tests/vcan/run-in-uml.sh):
// `cubreach sim --can vcan0,vcan1 --shm NAME` serves the virtual iCub boards in front of the
// ODE world and publishes its rendered pairs; the real cubreachd runs config/icub-sim-vcan.yaml
// on the `can` backend with the `shm` camera; `cubreach ctl hold` holds the arm, `track` runs
// the gaze on the daemon's vision of those pairs; the `shm` camera grabs them here too. Then,
// through the control socket: babble 100 poses (the ball aside), train, track (the ball back)
// and reach until a reach arrives.
// Then the simulator is killed (SIGKILL) in the middle of a reach: the daemon goes to FAULT
// with the silent boards as its cause, timed from the kill to the fault's cycle.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "apps/common/daemon_config.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "rt/clock.h"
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

// The daemon's config and the simulator's default --can-config describe the same boards.
TEST(SimVcanConfig, LoadsAndServesTheBoardsOfTheSimulatorsDefaultBuses) {
  app::RegisterBackends();
  const fs::path file = kSource / "config" / "icub-sim-vcan.yaml";
  const app::DaemonConfig config = app::LoadDaemonConfig(file);
  EXPECT_EQ(config.robot.backend, "can");
  const YAML::Node daemon = YAML::LoadFile(file.string());
  const YAML::Node boards =
      YAML::LoadFile((kSource / "config/can/vcan-right-arm-head.yaml").string());
  EXPECT_EQ(YAML::Dump(daemon["robot"]), YAML::Dump(boards["robot"]))
      << "config/icub-sim-vcan.yaml and config/can/vcan-right-arm-head.yaml have other buses";
}

TEST(SimVcan, HoldThroughTheBoardsFramesThroughShmAndFaultWhenTheSimulatorDies) {
  // Each line as it is printed: a test the harness stops at its time limit keeps its story.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  const fs::path dir = test_support::FreshTempDir("simvcan", "bringup");
  const fs::path socket = dir / "ctl.sock";
  const std::string shm = "/cubreach-simvcan-" + std::to_string(::getpid());
  const fs::path config = dir / "cubreachd.yaml";
  {
    const std::string text = ReplacedEverywhere(
        Edited(test_support::ReadText(kSource / "config" / "icub-sim-vcan.yaml"),
               {// The loop at SCHED_FIFO (the guest's root may): user-mode Linux runs every
                // process of the test on one CPU, with the simulator's physics and rendering
                // beside the daemon.
                {"realtime:\n  priority: 0\n", "realtime:\n  priority: 60\n"},
                // The loop's timing is bench/daemon's subject (as in
                // sim_activities_process_test.cc): while babbling, user-mode Linux overruns 5 ms
                // cycles in streaks.
                {"\nsafety:\n", "\nsafety:\n  overrun_streak: 100\n"},
                // A short babble: a small model (the in-process simulator test's recipe).
                {"\nmodel:\n", "\nmodel:\n  training: {epochs: 8, max_rules: 6, radius: 0.5}\n"},
                // The test's own ring and files.
                {"{name: /cubreach-sim}", "{name: " + shm + "}"}},
               "config/icub-sim-vcan.yaml"),
        "runs/sim-vcan/", dir.string() + "/");
    ASSERT_FALSE(HasFailure());
    std::ofstream out(config);
    out << text << "\ncontrol:\n  socket: " << socket.string()
        << "\nrecording:\n  dir: " << (dir / "recordings").string() << "\n";
  }

  {
    std::string out, err;  // the daemon's colour database, as the bring-up script makes it
    ASSERT_EQ(test_support::Run({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours", &out, &err, {}, 120s),
              0)
        << out << err;
  }
  // The bring-up's scenario, its eyes at 15 frames a second instead of 30. The guest is one
  // emulated CPU for the simulator's renderer, its boards, the daemon and its vision; at 30 Hz
  // they took ~90 % of a host CPU on a quiet host (108 s of CPU in a 121 s run), so that any
  // host load stalled the boards past their 15 ms silence bound. Half the frames halve the
  // renderer's and the vision's share (the simulator alone: 24 % of a host CPU at 30 Hz, 15 %
  // at 15 Hz); the daemon's bounds (stale vision 0.25 s, silent boards, FAULT within 50 ms)
  // are those of config/icub-sim-vcan.yaml.
  const fs::path scenario = dir / "ball-fixed-on-table-15hz.yaml";
  {
    std::ofstream out(scenario);
    out << test_support::ReadText(kSource / "config/scenarios/ball-fixed-on-table.yaml")
        << "cameras: {width: 320, height: 240, rate_hz: 15, noise_stddev: 0}\n";
  }
  test_support::Process sim(
      {CUBREACH_EXE, "sim", "--scenario", scenario.string(), "--can", "vcan0,vcan1", "--can-config",
       (kSource / "config/can/vcan-right-arm-head.yaml").string(), "--shm", shm, "--duration",
       "900", "--rt-priority", "70", "--wake-ms", "5"},
      dir / "sim");
  ASSERT_TRUE(WaitFor(60s, [&] { return sim.out().find("Ctrl-C stops") != std::string::npos; }))
      << sim.out() << sim.err();
  EXPECT_NE(sim.out().find("serving boards 1 2 3 4 (right_arm) on vcan0"), std::string::npos)
      << sim.out();
  EXPECT_NE(sim.out().find("serving boards 1 2 3 5 6 (head, torso) on vcan1"), std::string::npos)
      << sim.out();
  // The operator's hands: the ball aside for the babbling, back for the reaching.
  OperatorSession session(socket, &sim);
  ASSERT_TRUE(session.MoveBall(SIGUSR1, "ball aside: ")) << sim.out() << sim.err();

  // The simulator's pairs, through the `shm` backend's camera.
  shm_camera::ShmCameraOptions camera_options;
  camera_options.name = shm;
  // The simulator's heartbeat thread runs at normal priority beside its SCHED_FIFO boards on
  // the guest's one CPU: at the renderer's start it can miss the default 0.5 s.
  camera_options.writer_timeout_s = 5.0;
  shm_camera::ShmStereoCamera camera(camera_options);
  const hal::CameraIntrinsics left = camera.intrinsics(hal::Eye::kLeft);
  EXPECT_GT(left.fx, 0);
  hal::StereoFrame frame;
  std::uint64_t previous_sequence = 0;
  std::int64_t previous_stamp = -1;
  for (int i = 0; i < 3; ++i) {
    // The first pair waits for the renderer's start (software GL under user-mode Linux).
    const std::int64_t timeout_ns = i == 0 ? 30'000'000'000 : 10'000'000'000;
    ASSERT_EQ(camera.Grab(&frame, timeout_ns), hal::Status::kOk)
        << "pair " << i << ": " << hal::ToString(camera.Grab(&frame, 0)) << " "
        << camera.last_error() << "\n"
        << sim.out() << sim.err();
    EXPECT_GT(frame.sequence, previous_sequence);
    EXPECT_GT(frame.left_capture_ns, previous_stamp);
    EXPECT_EQ(frame.left.cols, left.width);
    EXPECT_EQ(frame.right.rows, left.height);
    previous_sequence = frame.sequence;
    previous_stamp = frame.left_capture_ns;
  }
  EXPECT_GT(cv::mean(frame.left)[1], 1.0) << "a black left image";
  {
    std::string out, err;  // and through `cubreach camera grab`
    ASSERT_EQ(test_support::Run(
                  {CUBREACH_EXE, "camera", "grab", "--shm", shm, "--count", "2", "--timeout", "10"},
                  dir / "grab", &out, &err, {}, 60s),
              0)
        << out << err;
    EXPECT_NE(out.find(shm + ": 320x240, fx "), std::string::npos) << out;
    EXPECT_NE(out.find(", 320x240\npair "), std::string::npos) << out;
  }

  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(session.WaitUntilEnabled(3, 180s)) << session.status().dump() << "\n"
                                                 << daemon.err() << "\n"
                                                 << sim.err();

  // `cubreach ctl hold`, until the daemon takes it: the daemon starts only once every board
  // has broadcast (CanRobot::WaitForBoards), but under user-mode Linux on a loaded machine a
  // board can still look silent for a cycle or two; hold leaves FAULT only once its cause has
  // gone.
  {
    std::string out, err;
    int code = -1;
    for (int attempt = 0; attempt < 20 && code != 0; ++attempt) {
      if (attempt > 0) std::this_thread::sleep_for(250ms);
      code = test_support::Run({CUBREACH_EXE, "ctl", "--socket", socket.string(), "hold"},
                               dir / "hold", &out, &err, {}, 30s);
    }
    ASSERT_EQ(code, 0) << out << err;
    EXPECT_NE(out.find("\"state\": \"HOLD\""), std::string::npos) << out;
  }
  // Held, and still held half a second later (a stall fault in between: held again).
  ASSERT_TRUE(session.HoldSteadily()) << session.status().dump();
  json status = session.status();
  EXPECT_TRUE(status["fault"].is_null()) << status.dump();
  for (const json& g : status["groups"]) {
    EXPECT_TRUE(g["enabled"].get<bool>()) << g.dump();
    EXPECT_EQ(g["faults"], "none") << g.dump();
    EXPECT_EQ(g["mode"], "position") << g.dump();
  }

  // Tracking: the daemon's vision thread reads the ring; the frames' stamps are on the robot
  // PC's clock, so their age is small; the gaze moves the head through the boards. A stall
  // fault meanwhile is counted, and the track started again from HOLD (at most 5 times).
  bool tracked = false;
  for (int attempt = 0; attempt < 6 && !tracked; ++attempt) {
    if (attempt > 0) {
      ASSERT_TRUE(session.FaultThenHold("tracking"));
    }
    const json track = session.Ask("track");
    if (!track["ok"].get<bool>()) {  // faulted again between hold and track
      ASSERT_EQ(session.Status()["state"], "FAULT") << track.dump() << session.status().dump();
      continue;
    }
    EXPECT_EQ(track["result"]["state"], "TRACKING");
    bool faulted = false;
    tracked = WaitFor(20s,
                      [&] {
                        status = session.Status();
                        faulted = status["state"] == "FAULT";
                        return faulted || status["activity"]["frames"].get<int>() >= 10;
                      }) &&
              !faulted;
    if (!faulted) break;
  }
  ASSERT_TRUE(tracked) << status.dump() << daemon.err();
  EXPECT_EQ(status["state"], "TRACKING") << status.dump();
  EXPECT_EQ(status["activity"]["mode"], "track");
  EXPECT_EQ(status["activity"]["cameras"], "shm");
  ASSERT_TRUE(status["activity"]["vision_age_s"].is_number()) << status.dump();
  EXPECT_LT(status["activity"]["vision_age_s"].get<double>(), 0.5) << status.dump();
  EXPECT_GE(status["activity"]["vision_age_s"].get<double>(), 0.0) << status.dump();

  // Babble, train and reach through the boards, as an operator would on the robot.
  BabbleTrainAndReach(session, config, dir / "babble.dat", 100, daemon);
  if (HasFatalFailure()) return;
  ASSERT_TRUE(fs::exists(dir / "model.json"));

  // Kill the world in the middle of a reach: its boards fall silent. The fault's own time
  // (its cycle's wake-up, CLOCK_MONOTONIC in the same kernel) against the kill's is the
  // daemon's reaction; the first status that shows it adds the test's round trips.
  bool reaching = false;
  for (int attempt = 0; attempt < 4 && !reaching; ++attempt) {
    ASSERT_TRUE(session.Track()) << session.status().dump() << daemon.err();
    ASSERT_TRUE(session.Ask("reach")["ok"].get<bool>());
    reaching =
        WaitFor(10s,
                [&] {
                  status = session.Status();
                  return status["state"] != "REACHING" || status["activity"]["phase"] == "servoing";
                }) &&
        status["state"] == "REACHING";
    if (!reaching && status["state"] == "FAULT") {
      ASSERT_TRUE(session.FaultThenHold("reaching"));
    }
  }
  ASSERT_TRUE(reaching) << status.dump();
  std::printf("stall faults before the kill: %d\n", session.stall_faults());
  RecordProperty("stall_faults_before_kill", std::to_string(session.stall_faults()));
  EXPECT_LE(session.stall_faults(), kStallFaultBudget) << "stall faults before the kill";
  const std::uint64_t cycle_before = status["cycle"];
  const std::int64_t killed_ns = rt::MonotonicNanos();
  sim.Signal(SIGKILL);
  std::int64_t seen_ns = 0;
  int polls = 0;
  while (rt::MonotonicNanos() - killed_ns < 2'000'000'000) {
    status = session.Status();
    ++polls;
    if (status["state"] == "FAULT") {
      seen_ns = rt::MonotonicNanos();
      break;
    }
  }
  ASSERT_NE(seen_ns, 0) << "no FAULT within 2 s of the kill: " << status.dump();
  const double seen_ms = static_cast<double>(seen_ns - killed_ns) * 1e-6;
  const double latency_ms =
      static_cast<double>(status["fault"]["time_ns"].get<std::int64_t>() - killed_ns) * 1e-6;
  const std::uint64_t fault_cycle = status["fault"]["cycle"];
  const double period_ms = status["loop"]["period_s"].get<double>() * 1e3;
  std::printf(
      "FAULT %.1f ms after the kill (its cycle's wake-up), seen by the test %.1f ms after it "
      "(%d status polls); faulted at cycle %llu, %llu cycles (%.0f ms) after a status taken "
      "before the kill\n",
      latency_ms, seen_ms, polls, static_cast<unsigned long long>(fault_cycle),
      static_cast<unsigned long long>(fault_cycle - cycle_before),
      static_cast<double>(fault_cycle - cycle_before) * period_ms);
  RecordProperty("fault_latency_ms", std::to_string(latency_ms));
  EXPECT_GT(latency_ms, 0.0) << "the fault came before the kill";
  // Within 50 ms: no cycle that woke 50 ms or more after the kill went without the fault.
  // That is the monitor's reaction whatever the load: a guest stalled by a busy host delays
  // the next cycle, not the verdict (the silence is timed on the frames' kernel stamps). A
  // monitor slowed to 60 ms is rejected (ASlowedSilenceDetectionFailsTheCheck, boards_test).
  const double missed_ms =
      static_cast<double>(status["fault"]["previous_cycle_ns"].get<std::int64_t>() - killed_ns) *
      1e-6;
  std::printf("the last cycle without the fault woke %.1f ms after the kill\n", missed_ms);
  RecordProperty("last_clear_cycle_after_kill_ms", std::to_string(missed_ms));
  EXPECT_LT(missed_ms, 50.0) << "a cycle that late after the kill still saw no fault";
  EXPECT_EQ(status["fault"]["cause"], "joint fault") << status.dump();
  EXPECT_NE(status["fault"]["description"].get<std::string>().find("silent"), std::string::npos)
      << status.dump();
  EXPECT_EQ(status["transitions"][0]["from"], "REACHING") << status.dump();
  EXPECT_EQ(status["transitions"][0]["to"], "FAULT") << status.dump();
  EXPECT_EQ(status["safe_state"], "hold");
  bool any_silent = false;
  for (const json& g : status["groups"]) {
    any_silent |= g["faults"].get<std::string>().find("silent") != std::string::npos;
  }
  EXPECT_TRUE(any_silent) << status.dump();

  // The boards stay silent: the fault persists (so it was no passing stall).
  const json again = session.Ask("hold");
  EXPECT_FALSE(again["ok"].get<bool>()) << again.dump();
  EXPECT_NE(again.value("error", "").find("the fault persists"), std::string::npos) << again.dump();
  EXPECT_GT(fault_cycle, cycle_before) << "the fault came before the kill";

  // The camera sees its writer gone (once the dead simulator is reaped).
  EXPECT_EQ(sim.Wait(5s), 128 + SIGKILL);
  hal::Status grabbed = hal::Status::kOk;
  for (int i = 0; i < 10 && grabbed == hal::Status::kOk; ++i) {
    grabbed = camera.Grab(&frame, 1'000'000'000);  // pairs left in the ring come first
  }
  EXPECT_EQ(grabbed, hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("is gone"), std::string::npos) << camera.last_error();

  // And so does the daemon's vision thread.
  EXPECT_TRUE(WaitFor(10s, [&] {
    return session.Status()["activity"]["vision"]["cameras_failed"] == true;
  })) << session.Ask("status").dump();

  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
  ::shm_unlink(shm.c_str());
}

}  // namespace
}  // namespace cubreach::daemon
