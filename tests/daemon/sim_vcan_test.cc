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
#include "apps/cubreachd/control_socket.h"
#include "control/dataset.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "rt/clock.h"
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

// Patient: no reply time is claimed here. In the guest the socket's thread runs at normal
// priority on one CPU beside the SCHED_FIFO loop and the simulator, and a loaded host once held a
// reply past 2 s.
json Ask(const fs::path& socket, const std::string& command, int timeout_ms = 10000) {
  return json::parse(SendRequest(socket, R"({"id":1,"command":")" + command + R"("})", timeout_ms));
}

bool WaitFor(std::chrono::milliseconds limit, const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return done();
}

TEST(SimVcan, HoldThroughTheBoardsFramesThroughShmAndFaultWhenTheSimulatorDies) {
  // Each line as it is printed: a test the harness stops at its time limit keeps its story.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  const fs::path dir = test_support::FreshTempDir("simvcan", "bringup");
  const fs::path socket = dir / "ctl.sock";
  const std::string shm = "/cubreach-simvcan-" + std::to_string(::getpid());
  const fs::path config = dir / "cubreachd.yaml";
  {
    // The loop at SCHED_FIFO (the guest's root may): user-mode Linux runs every process of
    // the test on one CPU, with the simulator's physics and rendering beside the daemon.
    std::string text = test_support::ReadText(kSource / "config" / "icub-sim-vcan.yaml");
    const std::string normal = "realtime:\n  priority: 0\n";
    ASSERT_NE(text.find(normal), std::string::npos);
    text.replace(text.find(normal), normal.size(), "realtime:\n  priority: 60\n");
    // The loop's timing is bench/daemon's subject (as in sim_activities_process_test.cc):
    // while babbling, user-mode Linux overruns 5 ms cycles in streaks.
    const std::string safety = "\nsafety:\n";
    ASSERT_NE(text.find(safety), std::string::npos);
    text.replace(text.find(safety), safety.size(), "\nsafety:\n  overrun_streak: 100\n");
    // A short babble: a small model (the in-process simulator test's recipe).
    const std::string model = "\nmodel:\n";
    ASSERT_NE(text.find(model), std::string::npos);
    text.replace(text.find(model), model.size(),
                 "\nmodel:\n  training: {epochs: 8, max_rules: 6, radius: 0.5}\n");
    // The test's own ring and files.
    const std::string ring = "{name: /cubreach-sim}";
    ASSERT_NE(text.find(ring), std::string::npos);
    text.replace(text.find(ring), ring.size(), "{name: " + shm + "}");
    for (std::size_t at; (at = text.find("runs/sim-vcan/")) != std::string::npos;) {
      text.replace(at, std::string("runs/sim-vcan/").size(), dir.string() + "/");
    }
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
  // The operator's hands: the ball aside for the babbling (SIGUSR1), back for the reaching
  // (SIGUSR2). True when the simulator says it moved the ball.
  const auto move_ball = [&](int signal, const std::string& said) {
    const auto count = [&] {
      std::size_t n = 0;
      const std::string out = sim.out();
      for (std::size_t at = out.find(said); at != std::string::npos; at = out.find(said, at + 1))
        ++n;
      return n;
    };
    const std::size_t before = count();
    sim.Signal(signal);
    return WaitFor(10s, [&] { return count() > before; });
  };
  ASSERT_TRUE(move_ball(SIGUSR1, "ball aside: ")) << sim.out() << sim.err();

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
  json status;
  // Its start locks its memory (mlockall): in the guest, on a host busy with two compilers,
  // the first cycle came only after more than a minute once.
  const bool ready = WaitFor(180s, [&] {
    try {
      status = Ask(socket, "status")["result"];
    } catch (const std::exception&) {
      return false;  // not listening yet
    }
    if (status["groups"].size() != 3) return false;
    for (const json& g : status["groups"]) {
      if (!g["enabled"].get<bool>()) return false;
    }
    return true;
  });
  ASSERT_TRUE(ready) << status.dump() << "\n" << daemon.err() << "\n" << sim.err();

  // `cubreach ctl hold`, until the daemon takes it: the daemon starts only once every board
  // has broadcast (CanRobot::WaitForBoards), but under user-mode Linux on a loaded machine a
  // board can still look silent for a cycle or two; hold leaves FAULT only once its cause has
  // gone.
  const auto hold = [&] {
    std::string out, err;
    int code = -1;
    for (int attempt = 0; attempt < 20 && code != 0; ++attempt) {
      if (attempt > 0) std::this_thread::sleep_for(250ms);
      code = test_support::Run({CUBREACH_EXE, "ctl", "--socket", socket.string(), "hold"},
                               dir / "hold", &out, &err, {}, 30s);
    }
    EXPECT_EQ(code, 0) << out << err;
    EXPECT_NE(out.find("\"state\": \"HOLD\""), std::string::npos) << out;
    return code == 0;
  };
  // After a stall fault, the arm is held again straight through the socket: a `cubreach ctl`
  // process takes seconds to start in the guest, and babbling or reaching loses them each time.
  const auto hold_again = [&] {
    json reply;
    const bool held = WaitFor(10s, [&] {
      reply = Ask(socket, "hold");
      return reply["ok"].get<bool>();
    });
    EXPECT_TRUE(held) << reply.dump();
    return held;
  };
  // Held, and still held half a second later. A stall fault (below) in between is counted and
  // the arm held again.
  int stall_faults = 0;
  for (int attempt = 0; attempt < 6; ++attempt) {
    ASSERT_TRUE(attempt == 0 ? hold() : hold_again());
    std::this_thread::sleep_for(500ms);
    status = Ask(socket, "status")["result"];
    if (status["state"] != "FAULT") break;
    ++stall_faults;
    std::printf("fault while holding: %s\n", status["fault"].dump().c_str());
  }
  EXPECT_EQ(status["state"], "HOLD") << status.dump();
  EXPECT_TRUE(status["fault"].is_null()) << status.dump();
  for (const json& g : status["groups"]) {
    EXPECT_TRUE(g["enabled"].get<bool>()) << g.dump();
    EXPECT_EQ(g["faults"], "none") << g.dump();
    EXPECT_EQ(g["mode"], "position") << g.dump();
  }

  // Tracking: the daemon's vision thread reads the ring; the frames' stamps are on the robot
  // PC's clock, so their age is small; the gaze moves the head through the boards. The whole
  // guest can stall for 100 ms and more when the host is loaded (CI ran this beside the demo):
  // the boards then look silent and the daemon faults, as it should. Such a fault before the
  // kill is counted, printed, and the track started again from HOLD (at most 5 times).
  bool tracked = false;
  for (int attempt = 0; attempt < 6 && !tracked; ++attempt) {
    if (attempt > 0) {
      ++stall_faults;
      std::printf("fault before the kill, attempt %d: %s\n", attempt,
                  status["fault"].dump().c_str());
      ASSERT_TRUE(hold_again());
    }
    const json track = Ask(socket, "track");
    if (!track["ok"].get<bool>()) {  // faulted again between hold and track
      status = Ask(socket, "status")["result"];
      ASSERT_EQ(status["state"], "FAULT") << track.dump() << status.dump();
      continue;
    }
    EXPECT_EQ(track["result"]["state"], "TRACKING");
    bool faulted = false;
    tracked = WaitFor(20s,
                      [&] {
                        status = Ask(socket, "status")["result"];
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

  // Babble, train and reach through the boards, as an operator would on the robot. A stall
  // fault on the way (above) is counted, the arm held again and the activity asked again.
  const auto fault_then_hold = [&](const std::string& during) {
    ++stall_faults;
    std::printf("fault while %s: %s\n", during.c_str(), status["fault"].dump().c_str());
    return hold_again();
  };
  // Asks `command` and waits up to `limit` for the daemon to leave `running`; false (the
  // fault counted and the arm held) on a fault.
  const auto run = [&](const std::string& command, const std::string& running,
                       std::chrono::seconds limit) {
    const json reply = json::parse(SendRequest(socket, command, 5000));
    status = Ask(socket, "status")["result"];
    if (!reply["ok"].get<bool>()) {
      EXPECT_EQ(status["state"], "FAULT") << "refused: " << reply.dump() << status.dump();
      if (status["state"] == "FAULT") (void)fault_then_hold(running);
      return false;
    }
    WaitFor(limit, [&] {
      status = Ask(socket, "status")["result"];
      return status["state"] != running;
    });
    if (status["state"] == "FAULT") {
      (void)fault_then_hold(running);
      return false;
    }
    return true;
  };
  ASSERT_TRUE(hold());
  constexpr int kPoses = 100;
  const auto babble_started = std::chrono::steady_clock::now();
  int poses = 0;
  for (int attempt = 0; attempt < 12 && poses < kPoses * 9 / 10; ++attempt) {
    (void)run(R"({"id":2,"command":"babble","poses":)" + std::to_string(kPoses - poses) + "}",
              "BABBLING", std::chrono::seconds(3 * kPoses));
    EXPECT_NE(status["state"], "BABBLING") << "babbling " << kPoses << " poses took too long";
    // The last captures reach the file within the main thread's next round.
    WaitFor(5s, [&] {
      status = Ask(socket, "status")["result"];
      return status["activity"]["dataset"]["captures_written"] ==
             status["activity"]["dataset"]["babbling"]["captures"];
    });
    poses = status["activity"]["dataset"]["poses"];
  }
  const double babble_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - babble_started).count();
  std::printf("babbled %d poses through the boards in %.0f s\n", poses, babble_s);
  ASSERT_GE(poses, kPoses * 9 / 10) << status.dump() << daemon.err();
  EXPECT_EQ(control::LoadBabblingDataset(dir / "babble.dat").num_poses(), poses);

  bool trained = false;
  for (int attempt = 0; attempt < 3 && !trained; ++attempt) {
    trained = run(R"({"id":3,"command":"train"})", "TRAINING", 300s);
  }
  ASSERT_TRUE(trained) << status.dump() << daemon.err();
  ASSERT_EQ(status["state"], "READY") << status.dump() << daemon.err();
  ASSERT_TRUE(fs::exists(dir / "model.json"));
  std::printf("trained: held-out RMSE %.2f px\n",
              status["activity"]["model"]["worst_check_rmse_px"].get<double>());

  // Track the ball, then reach it, until a reach arrives (at most three: each one's frames
  // adapt the model online). With the palm located from the other markers for training, the
  // first one did, here and on the in-process simulator.
  // Waits (30 s at most, a FAULT ends it) for the track to centre and triangulate the ball.
  const auto centred_while_tracking = [&] {
    return WaitFor(30s,
                   [&] {
                     status = Ask(socket, "status")["result"];
                     return status["state"] == "FAULT" || (status["activity"]["phase"] == "done" &&
                                                           status["activity"]["ball"].is_object());
                   }) &&
           status["state"] == "TRACKING";
  };
  const auto track = [&] {
    for (int attempt = 0; attempt < 4; ++attempt) {
      if (Ask(socket, "track")["ok"].get<bool>() && centred_while_tracking()) return true;
      status = Ask(socket, "status")["result"];
      if (status["state"] != "FAULT") break;
      if (!fault_then_hold("tracking")) break;
    }
    return false;
  };
  // The ball back once `track` has taken the arm from the last babbling pose to the servo's
  // start (the centre of the babbling box, clear of the ball's place); the gaze searches
  // meanwhile, and finds it in the track() below.
  app::RegisterBackends();
  const app::DaemonConfig loaded = app::LoadDaemonConfig(config);
  ASSERT_EQ(loaded.controller.arm_box_min_deg.size(), 6u);
  const auto at_box_centre = [&] {
    status = Ask(socket, "status")["result"];
    if (!status["activity"]["arm_deg"].is_array()) return false;
    for (std::size_t j = 0; j < 6; ++j) {
      const double centre =
          0.5 * (loaded.controller.arm_box_min_deg[j] + loaded.controller.arm_box_max_deg[j]);
      if (std::abs(status["activity"]["arm_deg"][j].get<double>() - centre) > 1.0) return false;
    }
    return true;
  };
  bool clear = false;
  for (int attempt = 0; attempt < 4 && !clear; ++attempt) {
    clear = Ask(socket, "track")["ok"].get<bool>() && WaitFor(30s, at_box_centre);
    if (!clear && status["state"] == "FAULT" && !fault_then_hold("tracking")) break;
  }
  ASSERT_TRUE(clear) << status.dump() << daemon.err();
  ASSERT_TRUE(move_ball(SIGUSR2, "ball back: ")) << sim.out() << sim.err();
  // That track goes on and finds the ball (a stall fault meanwhile: track() again below).
  const bool centred = centred_while_tracking();
  if (!centred && status["state"] == "FAULT") (void)fault_then_hold("tracking");

  std::string how;
  int reaches = 0;
  for (int attempt = 0; attempt < 6 && reaches < 3 && how != "succeeded"; ++attempt) {
    if (attempt > 0 || !centred) {
      ASSERT_TRUE(track()) << status.dump() << daemon.err() << sim.out();
    }
    if (!run(R"({"id":4,"command":"reach"})", "REACHING", 60s)) continue;  // a stall fault
    ++reaches;
    ASSERT_EQ(status["state"], "HOLD") << status.dump();
    how = status["activity"]["last_reach"];
    std::printf("reach %d %s (%s): error %.2f px after %.2f s, %d servo steps\n", reaches,
                how.c_str(), status["activity"]["servo"]["status"].get<std::string>().c_str(),
                status["activity"]["servo"]["error_px"].get<double>(),
                status["activity"]["servo"]["elapsed_s"].get<double>(),
                status["activity"]["servo"]["steps"].get<int>());
  }
  EXPECT_EQ(how, "succeeded") << status.dump();
  RecordProperty("reaches_to_success", std::to_string(reaches));

  // Kill the world in the middle of a reach: its boards fall silent. The fault's own time
  // (its cycle's wake-up, CLOCK_MONOTONIC in the same kernel) against the kill's is the
  // daemon's reaction; the first status that shows it adds the test's round trips.
  bool reaching = false;
  for (int attempt = 0; attempt < 4 && !reaching; ++attempt) {
    ASSERT_TRUE(track()) << status.dump() << daemon.err();
    ASSERT_TRUE(Ask(socket, "reach")["ok"].get<bool>());
    reaching =
        WaitFor(10s,
                [&] {
                  status = Ask(socket, "status")["result"];
                  return status["state"] != "REACHING" || status["activity"]["phase"] == "servoing";
                }) &&
        status["state"] == "REACHING";
    if (!reaching && status["state"] == "FAULT") {
      ASSERT_TRUE(fault_then_hold("reaching"));
    }
  }
  ASSERT_TRUE(reaching) << status.dump();
  std::printf("stall faults before the kill: %d\n", stall_faults);
  RecordProperty("stall_faults_before_kill", std::to_string(stall_faults));
  // Each is retried above, a bounded number of times per step; all together, more than this
  // many is no passing stall but a daemon or a guest that cannot keep its boards heard.
  constexpr int kStallFaultBudget = 8;
  EXPECT_LE(stall_faults, kStallFaultBudget) << "stall faults before the kill";
  const std::uint64_t cycle_before = status["cycle"];
  const std::int64_t killed_ns = rt::MonotonicNanos();
  sim.Signal(SIGKILL);
  std::int64_t seen_ns = 0;
  int polls = 0;
  while (rt::MonotonicNanos() - killed_ns < 2'000'000'000) {
    status = Ask(socket, "status")["result"];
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
  const json again = Ask(socket, "hold");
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
    return Ask(socket, "status")["result"]["activity"]["vision"]["cameras_failed"] == true;
  })) << Ask(socket, "status").dump();

  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
  ::shm_unlink(shm.c_str());
}

}  // namespace
}  // namespace cubreach::daemon
