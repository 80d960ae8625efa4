// cubreachd as a process on the simulator (config/icub-sim.yaml, the `sim` backend paced to the
// wall clock, its rendered cameras), driven through the control socket as an operator would:
// the ball aside (`ball aside`), babble, train, track (`ball back`), reach the ball, then
// (the ball aside again) reach a shown pose. The colours come from `cubreach demo
// --colours-only`. The babbling is short (a test's budget); the ball reach and the pose reach
// must arrive. A daemon started again on the same files resumes them, and refuses, with the
// model's reason, a ball put where the model knows no posture for it.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <regex>
#include <set>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/supervisor.h"
#include "control/dataset.h"
#include "control/forward_model.h"
#include "kinematics/frames.h"
#include "sim/scenario.h"
#include "tests/support/build_paths.h"
#include "tests/support/daemon_status.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/process.h"
#include "tests/support/ros_peers.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

json Ask(const fs::path& socket, const std::string& line) {
  return json::parse(SendRequest(socket, line, 10000));
}

using test_support::StatusUntil;

// config/icub-sim.yaml with every file in `dir`, and a short training recipe.
fs::path WriteConfig(const fs::path& dir) {
  std::ifstream in(fs::path(CUBREACH_SOURCE_DIR) / "config" / "icub-sim.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  text = std::regex_replace(text, std::regex("runs/cubreachd-sim/"), dir.string() + "/");
  text =
      std::regex_replace(text, std::regex("/tmp/cubreachd-sim.sock"), (dir / "ctl.sock").string());
  text = std::regex_replace(text, std::regex("/tmp/cubreachd-sim-recordings"),
                            (dir / "recordings").string());
  text = std::regex_replace(text, std::regex("targets_dir: config/targets"),
                            "targets_dir: " + dir.string());
  text = std::regex_replace(text, std::regex("config/scenarios/"),
                            std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/");
  // The loop's timing is bench/daemon's subject, and the overrun streak's fault has its own
  // test (DaemonCycle.OverrunStreakFaults); under ctest -j2 beside a user-mode Linux kernel this
  // 2-core VM stalls for milliseconds at times, which must not end this test in FAULT.
  text = std::regex_replace(text, std::regex("\nsafety:\n"), "\nsafety:\n  overrun_streak: 100\n");
  text = std::regex_replace(text, std::regex("  dataset: (.*)\n"),
                            "  dataset: $1\n  training: {epochs: 20, max_rules: 6, radius: 0.5}\n");
  const fs::path config = dir / "cubreachd.yaml";
  std::ofstream(config) << text;
  return config;
}

TEST(CubreachdOnTheSimulator, BabbleTrainTrackAndReachThroughTheControlSocket) {
  const fs::path dir = test_support::FreshTempDir("proc", "sim-activities");
  test_support::Process colours({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours");
  ASSERT_EQ(colours.Wait(120s), 0) << colours.err();
  ASSERT_TRUE(fs::exists(dir / "colors.yaml"));
  const fs::path config = WriteConfig(dir);
  // On the ROS 2 graph (loopback, a domain of its own), taking reach goals.
  const int domain = test_support::LockDdsDomain();
  std::ofstream(config, std::ios::app)
      << fmt::format("dds:\n  enabled: true\n  domain_id: {}\n  accept_commands: true\n", domain);
  const fs::path socket = dir / "ctl.sock";

  constexpr int kPoses = 100;
  {
    test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
    ASSERT_TRUE(daemon.started());
    json s = StatusUntil(socket, 60s, [](const json& r) { return r["running"] == true; });
    ASSERT_EQ(s["running"], true) << daemon.err();
    ASSERT_TRUE(s["activity"].is_object()) << s.dump();
    EXPECT_EQ(s["activity"]["vision"]["running"], true);
    EXPECT_TRUE(s["activity"]["model"].is_null()) << "no model yet";

    json reply = Ask(socket, R"({"id":2,"command":"reach"})");
    EXPECT_EQ(reply["ok"], false);
    EXPECT_NE(reply["error"].get<std::string>().find("no trained model: train first"),
              std::string::npos)
        << reply.dump();
    reply = Ask(socket, R"({"id":3,"command":"train"})");
    EXPECT_EQ(reply["ok"], false);

    // The operator takes the ball away for the babbling (the hand would meet it and be
    // stopped there: a pose that was not commanded).
    reply = Ask(socket, R"({"id":30,"command":"ball","action":"aside"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    EXPECT_EQ(reply["result"]["ball"], "aside");

    // Babbling: the poses go to the dataset file as they are captured.
    reply = Ask(socket, fmt::format(R"({{"id":4,"command":"babble","poses":{}}})", kPoses));
    ASSERT_EQ(reply["ok"], true) << reply.dump() << daemon.err();
    EXPECT_EQ(reply["result"]["state"], "BABBLING");
    s = StatusUntil(socket, 150s, [](const json& r) { return r["state"] != "BABBLING"; });
    ASSERT_EQ(s["state"], "HOLD") << s.dump() << daemon.err();
    EXPECT_EQ(s["transitions"][0]["cause"], "babbling done");
    // The last captures reach the file within the main thread's next round (20 ms).
    s = StatusUntil(socket, 10s, [](const json& r) {
      return r["activity"]["dataset"]["captures_written"] ==
             r["activity"]["dataset"]["babbling"]["captures"];
    });
    EXPECT_GE(s["activity"]["dataset"]["poses"].get<int>(), kPoses * 9 / 10) << s.dump();
    EXPECT_EQ(s["activity"]["dataset"]["babbling"]["unreached"], 0)
        << "nothing in the arm's way: " << s.dump();
    // Free motion through the daemon's limiter never looks like a contact.
    EXPECT_EQ(s["activity"]["dataset"]["babbling"]["contacts"], 0) << s.dump();
    EXPECT_TRUE(s["activity"]["dataset"]["babbling"]["last_contact"].is_null());
    // Every pose was visited or skipped: the workspace guard refuses the few whose path comes
    // within its clearance of the table (the arm starts where it fell onto it while idle).
    const json& babbled = s["activity"]["dataset"]["babbling"];
    EXPECT_EQ(babbled["visited"].get<int>() + babbled["skipped_unsafe"].get<int>() +
                  babbled["skipped_out_of_view"].get<int>(),
              kPoses)
        << s.dump();
    EXPECT_TRUE(s["activity"]["workspace_guard"].is_object()) << s.dump();
    const control::BabblingDataset dataset = control::LoadBabblingDataset(dir / "babble.dat");
    EXPECT_EQ(dataset.num_poses(), s["activity"]["dataset"]["poses"].get<int>());

    // Training in the background: the loop runs on, the arm holds; then READY with a model.
    reply = Ask(socket, R"({"id":5,"command":"train"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    s = StatusUntil(socket, 120s, [](const json& r) { return r["state"] != "TRAINING"; });
    ASSERT_EQ(s["state"], "READY") << s.dump() << daemon.err();
    ASSERT_TRUE(s["activity"]["model"].is_object()) << s.dump();
    EXPECT_TRUE(fs::exists(dir / "model.json"));
    const double held_out = s["activity"]["model"]["worst_check_rmse_px"].get<double>();
    EXPECT_GT(held_out, 0.0);
    std::printf("babbled %d poses, held-out RMSE %.2f px\n", dataset.num_poses(), held_out);

    // Tracking: the arm goes from the last babbling pose to the servo's start, the centre of
    // the babbling box (activities.servo_from_box_centre), out of the eyes' way, while the
    // gaze searches; the operator puts the ball back; the gaze centres and triangulates it.
    reply = Ask(socket, R"({"id":6,"command":"track"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    app::RegisterBackends();
    const app::DaemonConfig loaded = app::LoadDaemonConfig(config);
    ASSERT_EQ(loaded.controller.arm_box_min_deg.size(), 6u);
    ASSERT_EQ(loaded.controller.arm_box_max_deg.size(), 6u);
    const auto worst_from_box_centre = [&](const json& r) {
      double worst = 0.0;
      for (std::size_t j = 0; j < 6; ++j) {
        const double centre =
            0.5 * (loaded.controller.arm_box_min_deg[j] + loaded.controller.arm_box_max_deg[j]);
        worst = std::max(worst, std::abs(r["activity"]["arm_deg"][j].get<double>() - centre));
      }
      return worst;
    };
    s = StatusUntil(socket, 10s, [&](const json& r) { return worst_from_box_centre(r) < 0.5; });
    EXPECT_LT(worst_from_box_centre(s), 0.5) << s.dump();
    EXPECT_EQ(s["state"], "TRACKING");
    EXPECT_EQ(s["activity"]["gaze"], "searching") << "the ball is aside";
    reply = Ask(socket, R"({"id":31,"command":"ball","action":"back"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    s = StatusUntil(socket, 30s, [](const json& r) {
      return r["activity"]["phase"] == "done" && r["activity"]["ball"].is_object();
    });
    ASSERT_EQ(s["activity"]["phase"], "done") << s.dump() << daemon.err();
    EXPECT_EQ(s["activity"]["gaze"], "centred");
    EXPECT_LT(s["activity"]["ball"]["spread_m"].get<double>(), 0.01);
    const std::vector<double> ball = s["activity"]["ball"]["p_root_m"];

    // On the ROS 2 graph, while the gaze holds the ball and the arm waits (an independent
    // subscriber per topic): the ball where the scenario put it, and each marker the eyes
    // triangulate where the kinematics put it at the measured joints (the simulator's truth:
    // its robot placement and its markers in the hand frame).
    const sim::Scenario scenario = sim::LoadScenario(fs::path(CUBREACH_SOURCE_DIR) /
                                                     "config/scenarios/ball-fixed-on-table.yaml");
    const kinematics::IcubKinematics truth_kinematics = sim::ScenarioKinematics(scenario.robot);
    const std::vector<std::string> marker_names = app::MarkerNames(loaded.vision);
    ASSERT_EQ(marker_names.size(), 5u);
    {
      std::vector<std::unique_ptr<test_support::Process>> listeners;
      listeners.push_back(test_support::StartRosListener(domain, "rt/cubreach/ball", "point", 5,
                                                         15.0, dir / "still-ball"));
      for (const std::string& name : marker_names) {
        listeners.push_back(test_support::StartRosListener(
            domain, "rt/cubreach/markers/" + name, "point", 5, 8.0, dir / ("still-" + name)));
      }
      for (auto& listener : listeners) ASSERT_EQ(listener->Wait(40s), 0) << listener->err();
      const json still = Ask(socket, R"({"id":39,"command":"status"})")["result"];
      ASSERT_EQ(still["state"], "TRACKING") << still.dump();
      std::array<double, 7> arm{};
      for (std::size_t j = 0; j < 7; ++j) {
        arm[j] = still["activity"]["arm_deg"][j].get<double>() * std::numbers::pi / 180.0;
      }
      std::array<double, 3> torso{};
      for (std::size_t j = 0; j < 3; ++j) {
        torso[j] = loaded.controller.torso_deg[j] * std::numbers::pi / 180.0;
      }
      const Eigen::Isometry3d X_RootHand =
          truth_kinematics.X_RootHand(kinematics::Side::kRight, torso, arm);
      const Eigen::Vector3d ball_truth =
          truth_kinematics.X_RootWorld() * Eigen::Vector3d(scenario.ball.position[0],
                                                           scenario.ball.position[1],
                                                           scenario.ball.position[2]);
      const auto error_of = [](const json& message, const Eigen::Vector3d& truth) {
        EXPECT_EQ(message["frame_id"], "root");
        const std::vector<double> p = message["point"];
        return (Eigen::Vector3d(p[0], p[1], p[2]) - truth).norm();
      };
      const std::vector<json> balls = test_support::JsonLines(listeners[0]->out());
      EXPECT_EQ(balls.size(), 5u) << listeners[0]->err();
      for (const json& message : balls) {
        const double error = error_of(message, ball_truth);
        EXPECT_LT(error, 0.005) << message.dump();
        std::printf("ball over DDS: %.1f mm from the scenario's\n", error * 1e3);
      }
      int markers_heard = 0;
      for (std::size_t m = 0; m < marker_names.size(); ++m) {
        const std::vector<json> points = test_support::JsonLines(listeners[1 + m]->out());
        if (!points.empty()) ++markers_heard;
        const auto& p_Hand = scenario.robot.markers[m].position;
        const Eigen::Vector3d truth = X_RootHand * Eigen::Vector3d(p_Hand[0], p_Hand[1], p_Hand[2]);
        for (const json& message : points) {
          const double error = error_of(message, truth);
          EXPECT_LT(error, 0.005) << marker_names[m] << ": " << message.dump();
          std::printf("marker %s over DDS: %.1f mm from the kinematics'\n", marker_names[m].c_str(),
                      error * 1e3);
        }
      }
      // The hand is turned to the ball: some markers face away from the eyes.
      EXPECT_GE(markers_heard, 3);
    }

    // Reaching from the tracked ball, recorded: it runs (the servo takes steps) and ends;
    // HOLD either way.
    const fs::path recording = dir / "recordings" / "reach";
    reply = Ask(socket, R"({"id":40,"command":"record","action":"start","dir":"reach"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    // The ball and a marker on the graph while the reach is recorded: each message is in the
    // recording's MCAP file, the same stamp and the same point.
    std::vector<std::unique_ptr<test_support::Process>> reach_listeners;
    for (const std::string& topic :
         {std::string("rt/cubreach/ball"), "rt/cubreach/markers/" + marker_names[3]}) {
      reach_listeners.push_back(test_support::StartRosListener(
          domain, topic, "point", 20, 20.0,
          dir / ("reach-" + std::to_string(reach_listeners.size()))));
    }
    reply = Ask(socket, R"({"id":7,"command":"reach"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    s = StatusUntil(socket, 60s, [](const json& r) { return r["state"] != "REACHING"; });
    ASSERT_EQ(s["state"], "HOLD") << s.dump() << daemon.err();
    for (auto& listener : reach_listeners) ASSERT_EQ(listener->Wait(40s), 0) << listener->err();
    reply = Ask(socket, R"({"id":41,"command":"record","action":"stop"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    {
      const std::vector<json> mcap =
          test_support::DumpMcap(recording / "data" / "recording.mcap", dir);
      for (std::size_t l = 0; l < reach_listeners.size(); ++l) {
        const std::string topic =
            l == 0 ? "/cubreach/ball" : "/cubreach/markers/" + marker_names[3];
        std::map<std::pair<std::int64_t, std::int64_t>, std::vector<double>> recorded;
        for (const json& line : mcap) {
          if (line["topic"] != topic) continue;
          EXPECT_EQ(line["schema"], "geometry_msgs/msg/PointStamped");
          const json& m = line["message"];
          recorded[{m["header"]["stamp"]["sec"], m["header"]["stamp"]["nanosec"]}] = {
              m["point"]["x"], m["point"]["y"], m["point"]["z"]};
        }
        const std::vector<json> heard = test_support::JsonLines(reach_listeners[l]->out());
        EXPECT_GE(heard.size(), 10u) << topic << reach_listeners[l]->err();
        EXPECT_GE(recorded.size(), heard.size()) << topic;
        for (const json& message : heard) {
          const auto it = recorded.find({message["stamp"]["sec"], message["stamp"]["nanosec"]});
          ASSERT_NE(it, recorded.end()) << topic << " not recorded: " << message.dump();
          EXPECT_EQ(it->second, message["point"].get<std::vector<double>>()) << topic;
        }
        std::printf("%s: %zu messages over DDS, each in the MCAP file (%zu there)\n", topic.c_str(),
                    heard.size(), recorded.size());
      }
    }
    {
      // The set-points are the controller's while it commands, the daemon's hold's after.
      const test_support::Tsv t = test_support::ReadTsv(recording / "data" / "cycles.tsv");
      const std::size_t state = t.col("state"), arm_q = t.col("right_arm_q0"),
                        arm_ref = t.col("right_arm_qref0"), head_ref = t.col("head_qref0");
      int reaching = 0, holding = 0;
      for (const std::vector<double>& row : t.rows) {
        const auto st = static_cast<SupervisorState>(static_cast<int>(row[state]));
        if (st != SupervisorState::kReaching && st != SupervisorState::kHold) continue;
        (st == SupervisorState::kReaching ? reaching : holding) += 1;
        for (std::size_t j = 0; j < 7; ++j) {
          ASSERT_TRUE(std::isfinite(row[arm_ref + j]))
              << "arm joint " << j << " in " << ToString(st);
          // A set-point leads the joint by what the velocity limit lets it in a few cycles.
          EXPECT_LT(std::abs(row[arm_ref + j] - row[arm_q + j]), 0.1) << "arm joint " << j;
        }
        if (st == SupervisorState::kReaching) {
          for (std::size_t j = 0; j < 6; ++j) ASSERT_TRUE(std::isfinite(row[head_ref + j])) << j;
        }
      }
      EXPECT_GT(reaching, 500) << "the reach takes a second or more at 1 kHz";
      EXPECT_GT(holding, 0);
    }
    EXPECT_TRUE(s["fault"].is_null()) << s.dump();
    const std::string how = s["activity"]["last_reach"];
    // A learnt model's reach must arrive (100 poses, held-out ~2.4 px: the servo closes the
    // rest with what the eyes see, and the model adapts online while it reaches).
    EXPECT_EQ(how, "succeeded") << s.dump();
    EXPECT_GT(s["activity"]["servo"]["steps"].get<int>(), 0) << s.dump();
    std::printf("reach %s (%s, servo %s): error %.2f px after %.2f s\n", how.c_str(),
                s["activity"]["outcome"].get<std::string>().c_str(),
                s["activity"]["servo"]["status"].get<std::string>().c_str(),
                s["activity"]["servo"]["error_px"].get<double>(),
                s["activity"]["servo"]["elapsed_s"].get<double>());
    // Online adaptation: the reach's frames updated the model (RLS, primed with the dataset).
    const json& adaptation = s["activity"]["adaptation"];
    EXPECT_EQ(adaptation["enabled"], true) << s.dump();
    EXPECT_GT(adaptation["frames"].get<int>(), 0) << adaptation.dump();
    EXPECT_GT(adaptation["updates"].get<int>(), 0) << adaptation.dump();
    EXPECT_GT(adaptation["published"].get<int>(), 0) << adaptation.dump();
    std::printf("adaptation: %d frames, %d updates, %d outliers, last frame's error %.2f px\n",
                adaptation["frames"].get<int>(), adaptation["updates"].get<int>(),
                adaptation["outliers"].get<int>(), adaptation["mean_abs_error_px"].get<double>());

    // The same ball as a reach goal from the ROS 2 graph (cubreach/reach_goal, published by a
    // process of its own): through the socket, the supervisor and the limiters as `reach`, it
    // reaches the point and arrives.
    std::string out, err;
    ASSERT_EQ(
        test_support::Run({test_support::RosListenerExe().string(), "--domain",
                           std::to_string(domain), "--topic", "rt/cubreach/reach_goal",
                           "--publish-point", fmt::format("{},{},{}", ball[0], ball[1], ball[2]),
                           "--frame", "root", "--timeout-s", "20"},
                          dir / "reach-goal", &out, &err, test_support::DdsLoopbackEnv(), 60s),
        0)
        << err;
    s = StatusUntil(socket, 20s, [](const json& r) {
      return r["dds"]["commands"]["reach_goal"]["accepted"] == 1;
    });
    ASSERT_EQ(s["dds"]["commands"]["reach_goal"]["accepted"], 1) << s.dump() << daemon.err();
    EXPECT_EQ(s["activity"]["reach_target"].get<std::string>().rfind("point (", 0), 0u) << s.dump();
    s = StatusUntil(socket, 60s, [](const json& r) { return r["state"] != "REACHING"; });
    ASSERT_EQ(s["state"], "HOLD") << s.dump() << daemon.err();
    EXPECT_EQ(s["activity"]["last_reach"], "succeeded") << s.dump();
    std::printf("reach goal over DDS (%.3f, %.3f, %.3f) m: %s, error %.2f px\n", ball[0], ball[1],
                ball[2], s["activity"]["last_reach"].get<std::string>().c_str(),
                s["activity"]["servo"]["error_px"].get<double>());

    // reach pose FILE: a posture of the babbling box, away from the servo's start at its
    // centre, shown first (the targets are the markers as seen there), with the ball aside
    // (the hand would press on it there). A posture outside the box is refused.
    const fs::path outside = dir / "outside.yaml";
    std::ofstream(outside) << "joints_deg: [-20, 45, 60, 80, 30, -20]\n";
    reply = Ask(socket, R"({"id":8,"command":"reach","target":"pose","file":")" + outside.string() +
                            R"("})");
    EXPECT_EQ(reply["ok"], false);
    EXPECT_NE(reply["error"].get<std::string>().find(
                  "outside.yaml: joints_deg[2] = 60 is outside the box the model was babbled in"),
              std::string::npos)
        << reply.dump();
    // A request makes the daemon read nothing but a regular file beneath
    // activities.targets_dir, and its error never shows what a file holds.
    const fs::path fifo = dir / "fifo.yaml";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    for (const auto& [file, said] : std::vector<std::pair<std::string, std::string>>{
             {"/etc/shadow", "is not under"},
             {"/etc/passwd", "is not under"},
             {"/dev/urandom", "is not under"},
             {(dir / ".." / "etc").string(), "is not under"},
             {fifo.string(), "is a FIFO, not a file"},
             {dir.string(), "names a folder"}}) {
      reply =
          Ask(socket, R"({"id":31,"command":"reach","target":"pose","file":")" + file + R"("})");
      EXPECT_EQ(reply["ok"], false) << file << ": " << reply.dump();
      EXPECT_NE(reply.value("error", "").find(said), std::string::npos) << reply.dump();
      EXPECT_EQ(reply.value("error", "").find("root:"), std::string::npos) << reply.dump();
    }
    reply = Ask(socket, R"({"id":32,"command":"ball","action":"aside"})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    const fs::path pose = dir / "pose.yaml";
    const std::array<double, 6> goal{-18.0, 50.0, 46.0, 84.0, 24.0, -12.0};
    std::ofstream(pose) << fmt::format("joints_deg: [{}]\n", fmt::join(goal, ", "));
    reply = Ask(socket,
                R"({"id":9,"command":"reach","target":"pose","file":")" + pose.string() + R"("})");
    ASSERT_EQ(reply["ok"], true) << reply.dump();
    EXPECT_EQ(reply["result"]["state"], "REACHING");
    s = StatusUntil(socket, 60s, [](const json& r) { return r["state"] != "REACHING"; });
    ASSERT_EQ(s["state"], "HOLD") << s.dump() << daemon.err();
    EXPECT_TRUE(s["fault"].is_null()) << s.dump();
    EXPECT_EQ(s["activity"]["reach_target"], "pose " + pose.string() + " (shown)");
    const std::string pose_how = s["activity"]["last_reach"];
    EXPECT_EQ(pose_how, "succeeded") << s.dump() << daemon.err();
    EXPECT_GT(s["activity"]["servo"]["steps"].get<int>(), 0) << s.dump();
    double worst_deg = 0.0;
    for (std::size_t j = 0; j < goal.size(); ++j) {
      worst_deg =
          std::max(worst_deg, std::abs(s["activity"]["arm_deg"][j].get<double>() - goal[j]));
    }
    std::printf(
        "reach pose %s: error %.2f px after %.2f s, worst joint %.2f deg from the pose (arm %s, "
        "pose %s)\n",
        pose_how.c_str(), s["activity"]["servo"]["error_px"].get<double>(),
        s["activity"]["servo"]["elapsed_s"].get<double>(), worst_deg,
        s["activity"]["arm_deg"].dump().c_str(), json(goal).dump().c_str());
    // The servo started 8 deg away (the box centre), on what the eyes saw at the posture.
    EXPECT_LT(worst_deg, 4.0) << s.dump();
    std::printf("loop: %d overruns in %d cycles, wake-up p99 %.0f us\n",
                s["loop"]["overruns"].get<int>(), s["loop"]["cycles"].get<int>(),
                s["loop"]["wake_latency_us"]["p99"].get<double>());

    daemon.Signal(SIGTERM);
    EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
  }
  // The model as the reaches adapted it is kept (model.adapted_file).
  const fs::path adapted = dir / "model-adapted.json";
  ASSERT_TRUE(fs::exists(adapted));
  EXPECT_NE(control::ForwardModelToJson(control::LoadForwardModel(adapted)),
            control::ForwardModelToJson(control::LoadForwardModel(dir / "model.json")))
      << "the adapted networks differ from the trained ones";

  // Started again on the same files: the dataset is resumed and the adapted model loaded. The
  // operator has meanwhile put the ball 10 cm to the left (this daemon's scenario), outside
  // the box the model was babbled in.
  const fs::path far_scenario = dir / "ball-far-left.yaml";
  std::ofstream(far_scenario) << "name: ball-far-left\n"
                                 "table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}\n"
                                 "ball: {colour: red, radius: 0.04, position: [0.25, 0.0, 0.59], "
                                 "fixed: true}\n";
  std::string far_config;
  {
    std::ifstream in(config);
    far_config.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  far_config = std::regex_replace(far_config, std::regex("scenario: .*ball-fixed-on-table.yaml"),
                                  "scenario: " + far_scenario.string());
  ASSERT_NE(far_config.find(far_scenario.string()), std::string::npos);
  std::ofstream(dir / "cubreachd-far.yaml") << far_config;
  test_support::Process again({CUBREACHD_EXE, "--config", (dir / "cubreachd-far.yaml").string()},
                              dir / "again");
  json s = StatusUntil(socket, 60s, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(s["running"], true) << again.err();
  ASSERT_TRUE(s["activity"]["model"].is_object()) << s.dump();
  EXPECT_EQ(s["activity"]["model"]["file"], adapted.string());
  EXPECT_GE(s["activity"]["dataset"]["poses"].get<int>(), kPoses * 9 / 10);
  json reply = Ask(socket, R"({"id":10,"command":"reach"})");
  EXPECT_EQ(reply["ok"], true) << "a model: reaching is open without training again";
  reply = Ask(socket, R"({"id":11,"command":"hold"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  // Once the ball is tracked, a reach to it is refused with the model's reason (its servo,
  // rolled out on the model, stalls at the box's edges), and nothing moves towards it.
  reply = Ask(socket, R"({"id":13,"command":"track"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  s = StatusUntil(socket, 30s, [](const json& r) {
    return r["activity"]["phase"] == "done" && r["activity"]["ball"].is_object();
  });
  ASSERT_TRUE(s["activity"]["ball"].is_object()) << s.dump() << again.err();
  const std::int64_t transitions = s["num_transitions"];
  reply = Ask(socket, R"({"id":14,"command":"reach"})");
  EXPECT_EQ(reply["ok"], false) << reply.dump();
  const std::string refusal = reply.value("error", "");
  EXPECT_NE(refusal.find("reach refused: unreachable: the model's servo stalls"), std::string::npos)
      << refusal;
  EXPECT_NE(refusal.find("at the edge of the model's box"), std::string::npos) << refusal;
  std::printf("far ball: %s\n", refusal.c_str());
  s = StatusUntil(socket, 1s, [](const json&) { return false; });
  EXPECT_EQ(s["state"], "TRACKING") << "the refused reach changed nothing";
  EXPECT_EQ(s["num_transitions"], transitions);
  EXPECT_EQ(s["activity"]["last_reach_prediction"], refusal.substr(refusal.find("the model's")));
  reply = Ask(socket, R"({"id":15,"command":"hold"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  // Training again makes a new model: the adaptation of the old one is dropped.
  reply = Ask(socket, R"({"id":12,"command":"train"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  s = StatusUntil(socket, 60s, [](const json& r) {
    return r["state"] != "TRAINING" && r["activity"]["model"]["installed"] == 2;
  });
  ASSERT_EQ(s["state"], "READY") << s.dump() << again.err();
  EXPECT_EQ(s["activity"]["model"]["file"], (dir / "model.json").string());
  (void)StatusUntil(socket, 5s, [&](const json&) { return !fs::exists(adapted); });
  EXPECT_FALSE(fs::exists(adapted)) << again.err();
  again.Signal(SIGTERM);
  EXPECT_EQ(again.Wait(20s), 0) << again.err();
}

// Babbling with the head moving through the daemon: the gaze follows the hand at each pose (the
// arm's kinematics aim the eyes), spread by head_range_deg within the head's box; the dataset
// carries the head per row and trains into a model of the reference view.
TEST(CubreachdOnTheSimulator, BabblesWithTheHeadMovingAndTrains) {
  const fs::path dir = test_support::FreshTempDir("proc", "sim-head-moving");
  test_support::Process colours({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours");
  ASSERT_EQ(colours.Wait(120s), 0) << colours.err();
  const fs::path config = WriteConfig(dir);
  {
    std::ifstream in(config);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    text = std::regex_replace(text, std::regex("\nbabbling:\n"),
                              "\nbabbling:\n  gaze_follows_hand: true\n"
                              "  head_range_deg: [3.0, 0.0, 4.0, 2.0, 2.0, 0.0]\n");
    ASSERT_NE(text.find("head_range_deg"), std::string::npos);
    // 60 poses are too few for the hybrid epochs' parameters (the clustering finds ~16 rules at
    // any radius): the clustered model with least-squares consequents.
    text = std::regex_replace(text, std::regex("training: \\{[^}]*\\}"),
                              "training: {epochs: 0, radius: 1.0}");
    ASSERT_NE(text.find("training: {epochs: 0, radius: 1.0}"), std::string::npos);
    std::ofstream(config) << text;
  }
  const fs::path socket = dir / "ctl.sock";
  constexpr int kPoses = 60;
  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(daemon.started());
  json s = StatusUntil(socket, 60s, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(s["running"], true) << daemon.err();
  json reply = Ask(socket, R"({"id":1,"command":"ball","action":"aside"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  reply = Ask(socket, fmt::format(R"({{"id":2,"command":"babble","poses":{}}})", kPoses));
  ASSERT_EQ(reply["ok"], true) << reply.dump() << daemon.err();
  s = StatusUntil(socket, 150s, [](const json& r) { return r["state"] != "BABBLING"; });
  ASSERT_EQ(s["state"], "HOLD") << s.dump() << daemon.err();
  s = StatusUntil(socket, 10s, [](const json& r) {
    return r["activity"]["dataset"]["captures_written"] ==
           r["activity"]["dataset"]["babbling"]["captures"];
  });
  EXPECT_GE(s["activity"]["dataset"]["poses"].get<int>(), kPoses * 8 / 10) << s.dump();
  // Every head target is one the head can reach (clamped into its box): the captures do not
  // wait for it in vain.
  EXPECT_LE(s["activity"]["dataset"]["babbling"]["timeouts"].get<int>(), kPoses / 10) << s.dump();
  const control::BabblingDataset dataset = control::LoadBabblingDataset(dir / "babble.dat");
  ASSERT_TRUE(dataset.header().head_moves());
  // The rows carry the head the encoders measured: a posture per pose, none of them the
  // reference one (the gaze turned to the hand), all within the head's reach of it.
  std::set<double> yaws;
  double widest_deg = 0.0;
  for (const control::Observation& o : dataset.observations()) {
    yaws.insert(o.head[2]);
    for (std::size_t i = 0; i < 6; ++i) {
      widest_deg = std::max(widest_deg, std::fabs(o.head[i] - dataset.header().head_rad[i]) *
                                            180.0 / std::numbers::pi);
    }
  }
  EXPECT_GE(static_cast<int>(yaws.size()), dataset.num_poses() * 9 / 10);
  EXPECT_GT(widest_deg, 1.0);
  EXPECT_LT(widest_deg, 30.0);
  reply = Ask(socket, R"({"id":3,"command":"train"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  s = StatusUntil(socket, 120s, [](const json& r) { return r["state"] != "TRAINING"; });
  ASSERT_EQ(s["state"], "READY") << s.dump() << daemon.err();
  const control::ForwardModelBundle model = control::LoadForwardModel(dir / "model.json");
  // Its report says the networks predict in the reference view.
  bool noted = false;
  for (const std::string& note : model.report.notes)
    noted = noted || note.find("the head moved") == 0;
  EXPECT_TRUE(noted);
  std::printf("head moving: %d poses, heads up to %.1f deg from the reference, held-out %.2f px\n",
              dataset.num_poses(), widest_deg,
              s["activity"]["model"]["worst_check_rmse_px"].get<double>());
  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
}

// While tracking, `reload` swaps the vision thresholds in (the ball's smallest blob made
// larger than the image: the gaze loses it), refuses a colour the database lacks (file, line,
// key; the running vision stays), and swaps the first thresholds back (the gaze centres the
// ball again). The controller's gains go in with the same reload; the track is never restarted.
TEST(CubreachdOnTheSimulator, AReloadWhileTrackingSwapsTheVisionThresholdsAndGainsIn) {
  const fs::path dir = test_support::FreshTempDir("proc", "sim-reload");
  test_support::Process colours({CUBREACH_EXE, "demo", "--colours-only", "--out", dir.string()},
                                dir / "colours");
  ASSERT_EQ(colours.Wait(120s), 0) << colours.err();
  const fs::path config = WriteConfig(dir);
  const fs::path socket = dir / "ctl.sock";
  std::ifstream in(config);
  const std::string seeing((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string ball_object = "- {color: ball, min_likelihood: 0.1, min_area_px: 20}";
  ASSERT_NE(seeing.find(ball_object), std::string::npos);

  test_support::Process daemon({CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  ASSERT_TRUE(daemon.started());
  json s = StatusUntil(socket, 60s, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(s["running"], true) << daemon.err();
  json reply = Ask(socket, R"({"id":2,"command":"track"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  s = StatusUntil(socket, 30s, [](const json& r) { return r["activity"]["gaze"] == "centred"; });
  ASSERT_EQ(s["activity"]["gaze"], "centred") << s.dump() << daemon.err();
  const int transitions = s["num_transitions"];

  std::string blind = seeing;
  blind.replace(blind.find(ball_object), ball_object.size(),
                "- {color: ball, min_likelihood: 0.1, min_area_px: 1000000}");
  blind = std::regex_replace(blind, std::regex("\ncontroller:\n"),
                             "\ncontroller:\n  gaze: {gain_per_s: 3.0}\n");
  std::ofstream(config) << blind;
  reply = Ask(socket, R"({"id":3,"command":"reload"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump() << daemon.err();
  EXPECT_EQ(reply["result"]["changed"],
            json::array({"controller.gaze.gain_per_s: 4 -> 3",
                         "vision.objects[0].min_area_px: 20 -> 1000000"}))
      << reply.dump();
  s = StatusUntil(socket, 10s, [](const json& r) {
    return r["activity"]["vision"]["reloads"] == 1 && r["activity"]["gaze"] == "searching";
  });
  EXPECT_EQ(s["activity"]["vision"]["reloads"], 1) << s.dump();
  EXPECT_EQ(s["activity"]["gaze"], "searching") << "no ball blob is that large: " << s.dump();
  EXPECT_EQ(s["tunables"]["controller"]["gaze"]["gain_per_s"], 3.0) << s.dump();
  const int generation = s["tunables"]["generation"];

  // A colour the database lacks: refused where the file names it; the running vision stays.
  std::string unknown = blind;
  const std::size_t at = unknown.find("color: ball");
  unknown.replace(at, std::string("color: ball").size(), "color: no_such_colour");
  const int line = static_cast<int>(std::count(unknown.begin(), unknown.begin() + at, '\n')) + 1;
  std::ofstream(config) << unknown;
  reply = Ask(socket, R"({"id":4,"command":"reload"})");
  EXPECT_EQ(reply["ok"], false) << reply.dump();
  EXPECT_EQ(reply["key"], "vision.objects[0].color") << reply.dump();
  EXPECT_EQ(reply["line"], line) << reply.dump();
  EXPECT_EQ(reply["file"], config.string()) << reply.dump();
  EXPECT_NE(
      reply["error"].get<std::string>().find("'no_such_colour' is not in the colour database"),
      std::string::npos)
      << reply.dump();
  std::this_thread::sleep_for(500ms);
  s = Ask(socket, R"({"id":5,"command":"status"})")["result"];
  EXPECT_EQ(s["activity"]["vision"]["reloads"], 1) << s.dump();
  EXPECT_EQ(s["tunables"]["generation"], generation) << s.dump();
  EXPECT_EQ(s["activity"]["gaze"], "searching") << s.dump();

  // The first thresholds again: the ball is seen and centred; the track ran on throughout.
  std::ofstream(config) << seeing;
  reply = Ask(socket, R"({"id":6,"command":"reload"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  s = StatusUntil(socket, 30s, [](const json& r) {
    return r["activity"]["vision"]["reloads"] == 2 && r["activity"]["gaze"] == "centred";
  });
  EXPECT_EQ(s["activity"]["gaze"], "centred") << s.dump() << daemon.err();
  EXPECT_EQ(s["state"], "TRACKING");
  EXPECT_EQ(s["num_transitions"], transitions) << "the track was not restarted: " << s.dump();
  EXPECT_EQ(s["tunables"]["controller"]["gaze"]["gain_per_s"], 4.0) << s.dump();
  EXPECT_NE(daemon.err().find("vision: reloaded settings in use from frame"), std::string::npos)
      << daemon.err();

  daemon.Signal(SIGTERM);
  EXPECT_EQ(daemon.Wait(20s), 0) << daemon.err();
}

}  // namespace
}  // namespace cubreach::daemon
