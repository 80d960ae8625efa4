// cubreachd on the ROS 2 graph, as processes: the daemon (fake backend, `dds` on) and a
// subscriber that shares none of its code (ros_listener: its own IDL, Cyclone's C API). All
// DDS traffic stays on loopback: the daemon's `dds` section says `lo`, and the listener gets
// CYCLONEDDS_URI with multicast off and 127.0.0.1 as its peer. Each test locks a domain of its
// own (test_support::LockDdsDomain), so that tests running at the same time never hear each
// other.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "apps/cubreachd/control_socket.h"
#include "tests/support/build_paths.h"
#include "tests/support/daemon_status.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/netns_pair.h"
#include "tests/support/process.h"
#include "tests/support/ros_peers.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// The fake groups' joints start at their lower limits (home clamped into the range), so each
// group's positions are values of its own.
constexpr double kArmHome = 0.25;
constexpr double kHeadHome = -0.3;

using test_support::JsonLines;

class DaemonDds : public ::testing::Test {
 protected:
  // `netns`: the daemon runs in its namespace a (and the listeners in b).
  void StartDaemon(const std::string& dds_section, const test_support::NetnsPair* netns = nullptr) {
    netns_ = netns;
    const std::filesystem::path config = dir_ / "cubreachd.yaml";
    std::ofstream(config) << fmt::format(
        "loop:\n  period_s: 0.002\n"
        "realtime:\n  priority: 0\n"
        "robot:\n  backend: fake\n  options:\n    groups:\n"
        "      right_arm: {{num_joints: 7, min_position: {}, max_position: 1.5}}\n"
        "      head: {{num_joints: 6, min_position: -1.0, max_position: {}}}\n"
        "control:\n  socket: {}\n"
        "recording:\n  dir: {}\n"
        "safety:\n  overrun_streak: 100000\n"
        "{}",
        kArmHome, kHeadHome, socket_.string(), (dir_ / "recordings").string(), dds_section);
    const std::vector<std::string> argv{CUBREACHD_EXE, "--config", config.string()};
    daemon_ = std::make_unique<test_support::Process>(netns_ ? netns_->InA(argv) : argv,
                                                      dir_ / "cubreachd");
    ASSERT_TRUE(daemon_->started());
    const auto deadline = Clock::now() + 30s;
    while (Clock::now() < deadline) {
      try {
        if (Ask("status")["result"]["running"] == true) return;
      } catch (const std::exception&) {
        // not listening yet
      }
      ASSERT_EQ(daemon_->Wait(0ms), -1) << "cubreachd exited\n" << daemon_->err();
      std::this_thread::sleep_for(20ms);
    }
    FAIL() << "cubreachd did not come up\n" << daemon_->err();
  }

  nlohmann::json Ask(const std::string& command, const std::string& extra = "") {
    return nlohmann::json::parse(daemon::SendRequest(
        socket_, R"({"id":1,"command":")" + command + "\"" + extra + "}", 10000));
  }

  // Runs the listener to its end; its stdout's JSON lines.
  std::vector<nlohmann::json> Listen(int domain, const std::string& topic, const std::string& type,
                                     int count, double timeout_s) {
    std::string out, err;
    const std::vector<std::string> argv =
        test_support::RosListenerArgs(domain, topic, type, count, timeout_s);
    const int code = test_support::Run(
        netns_ ? netns_->InB(argv) : argv, dir_ / ("listener-" + std::to_string(listeners_++)),
        &out, &err, netns_ ? netns_->CycloneEnvInB() : test_support::DdsLoopbackEnv(),
        std::chrono::milliseconds(static_cast<int>(timeout_s * 1000) + 30000));
    EXPECT_EQ(code, 0) << err;
    return JsonLines(out);
  }

  // Publishes one reach goal (ros_listener --publish-point); its exit code.
  int PublishGoal(int domain, const std::string& point, const std::string& frame,
                  double timeout_s = 20.0) {
    std::string out, err;
    return test_support::Run(
        {test_support::RosListenerExe().string(), "--domain", std::to_string(domain), "--topic",
         "rt/cubreach/reach_goal", "--publish-point", point, "--frame", frame, "--timeout-s",
         std::to_string(timeout_s)},
        dir_ / ("publisher-" + std::to_string(listeners_++)), &out, &err,
        test_support::DdsLoopbackEnv(), std::chrono::seconds(60));
  }

  // Publishes one joint trajectory (ros_listener --publish-trajectory); its exit code.
  int PublishTrajectory(int domain, const std::string& spec) {
    std::string out, err;
    return test_support::Run(
        {test_support::RosListenerExe().string(), "--domain", std::to_string(domain), "--topic",
         "rt/cubreach/joint_trajectory", "--publish-trajectory", spec, "--timeout-s", "20"},
        dir_ / ("publisher-" + std::to_string(listeners_++)), &out, &err,
        test_support::DdsLoopbackEnv(), std::chrono::seconds(60));
  }

  // Polls `status` until its dds.commands.`which` satisfies `done`.
  nlohmann::json WaitCommands(const std::function<bool(const nlohmann::json&)>& done,
                              const std::string& which = "reach_goal") {
    const auto counters = [&](nlohmann::json status) {  // a copy: a key it lacks reads as null
      return status["dds"]["commands"][which];
    };
    return counters(test_support::StatusUntil(
        socket_, 20s, [&](const nlohmann::json& status) { return done(counters(status)); }));
  }

  std::string DaemonLog() {
    std::ifstream in(dir_ / "cubreachd.err");
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }

  // The MCAP file's messages as JSON, decoded by tests/ros2/node/dump_mcap.cjs.
  std::vector<nlohmann::json> DumpMcap(const std::filesystem::path& file) {
    return test_support::DumpMcap(file, dir_);
  }

  std::string Section(int domain) const {
    return fmt::format(
        "dds:\n  enabled: true\n  domain_id: {}\n  interface: lo\n  joint_states_rate_hz: 100\n"
        "  status_rate_hz: 20\n",
        domain);
  }

  void ExpectJointStatesAsTheRecordingHasThem(int domain);

  void SetUp() override {
    dir_ = test_support::FreshTempDir(
        "dds", ::testing::UnitTest::GetInstance()->current_test_info()->name());
    socket_ = dir_ / "d.sock";
  }

  std::filesystem::path dir_, socket_;
  const test_support::NetnsPair* netns_{nullptr};
  std::unique_ptr<test_support::Process> daemon_;
  int listeners_{0};
};

// Records while an independent subscriber takes 60 joint states; they must be what the
// recording says, and the recording's MCAP file must be its table.
void DaemonDds::ExpectJointStatesAsTheRecordingHasThem(int domain) {
  const std::filesystem::path recording = dir_ / "recordings" / "rec";
  const nlohmann::json started =
      Ask("record", R"(,"action":"start","dir":")" + recording.string() + "\"");
  ASSERT_EQ(started["ok"], true) << started.dump();
  const std::vector<nlohmann::json> messages =
      Listen(domain, "rt/joint_states", "joint_states", 60, 30.0);
  const nlohmann::json status = Ask("status");
  ASSERT_EQ(Ask("record", R"(,"action":"stop")")["ok"], true);

  ASSERT_EQ(messages.size(), 60u) << daemon_->err();
  // The recording's joints, in its column order ("<group>_q<j>": the fake backend names
  // joint j of a group "<group>_<j>"), from its last row.
  const test_support::Tsv table = test_support::ReadTsv(recording / "data" / "cycles.tsv");
  ASSERT_FALSE(table.rows.empty());
  std::vector<std::string> names;
  std::vector<double> recorded_q, recorded_qd;
  for (const std::string& column : table.columns) {
    const std::size_t q = column.rfind("_q");
    if (q == std::string::npos || column.find("_qd") != std::string::npos ||
        column.find("_qref") != std::string::npos) {
      continue;
    }
    const std::string group = column.substr(0, q), joint = column.substr(q + 2);
    names.push_back(group + "_" + joint);
    recorded_q.push_back(table.rows.back()[table.col(column)]);
    recorded_qd.push_back(table.rows.back()[table.col(group + "_qd" + joint)]);
  }
  ASSERT_EQ(names.size(), 13u);
  ASSERT_EQ(std::count(recorded_q.begin(), recorded_q.end(), kArmHome), 7);
  ASSERT_EQ(std::count(recorded_q.begin(), recorded_q.end(), kHeadHome), 6);

  std::vector<double> stamps;
  for (const nlohmann::json& m : messages) {
    EXPECT_EQ(m["name"].get<std::vector<std::string>>(), names);
    EXPECT_EQ(m["position"].get<std::vector<double>>(), recorded_q);
    EXPECT_EQ(m["velocity"].get<std::vector<double>>(), recorded_qd);
    EXPECT_TRUE(m["effort"].empty());
    stamps.push_back(m["stamp"]["sec"].get<double>() + m["stamp"]["nanosec"].get<double>() * 1e-9);
  }
  // Wall-clock stamps (ROS time), increasing, one every 5 cycles of 2 ms: the median gap is
  // 10 ms even when a loaded machine delays some.
  const double now_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  EXPECT_NEAR(stamps.back(), now_s, 60.0);
  std::vector<double> gaps;
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    EXPECT_GT(stamps[i], stamps[i - 1]);
    gaps.push_back(stamps[i] - stamps[i - 1]);
  }
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  EXPECT_NEAR(gaps[gaps.size() / 2], 0.010, 0.0015);

  // The recording's MCAP, read and decoded by tools we did not write (@mcap/core with every
  // CRC checked, @foxglove/rosmsg2-serialization with the file's own schemas): a message per
  // recorded cycle on each channel, the table's rows, and every joint state the listener got
  // among them, stamped alike and equal.
  const std::vector<nlohmann::json> mcap = DumpMcap(recording / "data" / "recording.mcap");
  std::map<std::pair<std::int64_t, std::int64_t>, nlohmann::json> recorded_joints;
  std::vector<nlohmann::json> telemetry;
  for (const nlohmann::json& m : mcap) {
    if (m["topic"] == "/joint_states") {
      EXPECT_EQ(m["schema"], "sensor_msgs/msg/JointState");
      const nlohmann::json& stamp = m["message"]["header"]["stamp"];
      recorded_joints[{stamp["sec"].get<std::int64_t>(), stamp["nanosec"].get<std::int64_t>()}] =
          m["message"];
    } else if (m["topic"] == "/cubreach/telemetry") {
      EXPECT_EQ(m["schema"], "std_msgs/msg/Float64MultiArray");
      telemetry.push_back(m["message"]);
    } else {
      ADD_FAILURE() << "unexpected topic " << m["topic"];
    }
  }
  EXPECT_EQ(recorded_joints.size(), table.rows.size());
  ASSERT_EQ(telemetry.size(), table.rows.size());
  for (std::size_t r = 0; r < table.rows.size(); r += 97) {
    const nlohmann::json& data = telemetry[r]["data"];
    ASSERT_EQ(data.size(), table.columns.size());
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      const double recorded = table.rows[r][c];
      if (std::isnan(recorded)) {
        EXPECT_TRUE(data[c].is_null()) << table.columns[c];
      } else {
        EXPECT_EQ(data[c].get<double>(), recorded) << table.columns[c] << " row " << r;
      }
    }
  }
  int matched = 0;
  for (const nlohmann::json& m : messages) {
    const auto found = recorded_joints.find(
        {m["stamp"]["sec"].get<std::int64_t>(), m["stamp"]["nanosec"].get<std::int64_t>()});
    if (found == recorded_joints.end()) continue;  // published before or after the recording
    ++matched;
    EXPECT_EQ(found->second["name"], m["name"]);
    EXPECT_EQ(found->second["position"], m["position"]);
    EXPECT_EQ(found->second["velocity"], m["velocity"]);
  }
  // The listener's messages came while the daemon recorded (it started first, stopped after).
  EXPECT_GE(matched, 50) << "of " << messages.size();

  // The daemon's own account: what it published and that a reader matched.
  ASSERT_TRUE(status["result"].contains("dds")) << status.dump();
  const nlohmann::json& topic = status["result"]["dds"]["topics"]["rt/joint_states"];
  EXPECT_GE(topic["published"].get<int>(), 60);
  EXPECT_EQ(topic["failed"], 0);
}

TEST_F(DaemonDds, JointStatesReachASubscriberOfItsOwnAsTheRecordingHasThem) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(Section(domain));
  ExpectJointStatesAsTheRecordingHasThem(domain);
}

// The same across a network interface: the daemon in one network namespace, bound to its end
// of a veth pair, the subscriber in another (namespaces this test makes: it needs root).
TEST_F(DaemonDds, JointStatesCrossTwoNetworkNamespacesAsTheRecordingHasThem) {
  const test_support::NetnsPair netns;
  if (!netns.ok()) GTEST_SKIP() << "no network namespaces here: " << netns.why();
  const int domain = test_support::LockDdsDomain();
  StartDaemon(fmt::format("dds:\n  enabled: true\n  domain_id: {}\n  interface: {}\n"
                          "  peers: [{}]\n  joint_states_rate_hz: 100\n  status_rate_hz: 20\n",
                          domain, netns.veth_a(), test_support::NetnsPair::kAddressB),
              &netns);
  ExpectJointStatesAsTheRecordingHasThem(domain);
  daemon_.reset();  // out of the namespace before it goes
  netns_ = nullptr;
}

TEST_F(DaemonDds, StatusIsTheStatusRepliesJson) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(Section(domain));
  const std::vector<nlohmann::json> messages =
      Listen(domain, "rt/cubreach/status", "string", 3, 30.0);
  ASSERT_EQ(messages.size(), 3u) << daemon_->err();
  std::uint64_t last_cycle = 0;
  for (const nlohmann::json& m : messages) {
    const nlohmann::json status = nlohmann::json::parse(m["data"].get<std::string>());
    EXPECT_EQ(status["running"], true);
    EXPECT_EQ(status["state"], Ask("status")["result"]["state"]);
    EXPECT_GT(status["cycle"].get<std::uint64_t>(), last_cycle);
    last_cycle = status["cycle"].get<std::uint64_t>();
    EXPECT_EQ(status["groups"].size(), 2u);
  }
}

TEST_F(DaemonDds, ReachGoalsAreNotTakenUnlessCommandsAreAccepted) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(Section(domain));
  // No reader of cubreach/reach_goal: the publisher finds no subscriber to match.
  EXPECT_EQ(PublishGoal(domain, "0.25,0,0.59", "root", 3.0), 3);
  const nlohmann::json status = Ask("status")["result"];
  EXPECT_FALSE(status["dds"].contains("commands")) << status["dds"].dump();
  EXPECT_EQ(status["state"], "IDLE");
  EXPECT_EQ(DaemonLog().find("reach_goal ("), std::string::npos) << DaemonLog();
}

TEST_F(DaemonDds, AReachGoalGoesThroughTheSupervisorAndAMalformedOneIsIgnored) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(Section(domain) + "  accept_commands: true\n");
  const std::string state = Ask("status")["result"]["state"];
  // A well-formed goal reaches the supervisor, which refuses it as it would refuse `cubreach
  // ctl reach point`: the fake robot has no cameras or model (no activities).
  ASSERT_EQ(PublishGoal(domain, "0.25,0,0.59", "root"), 0);
  nlohmann::json goals =
      WaitCommands([](const nlohmann::json& g) { return g.value("refused", 0) == 1; });
  EXPECT_EQ(goals["received"], 1) << goals.dump();
  EXPECT_EQ(goals["refused"], 1) << goals.dump();
  EXPECT_EQ(goals["accepted"], 0) << goals.dump();
  EXPECT_NE(DaemonLog().find("cubreach/reach_goal (0.250, 0.000, 0.590) m refused: 'reach' needs "
                             "the activities"),
            std::string::npos)
      << DaemonLog();
  // Another frame, and a coordinate that is no number: logged, and nothing is asked.
  ASSERT_EQ(PublishGoal(domain, "0.25,0,0.59", "map"), 0);
  ASSERT_EQ(PublishGoal(domain, "nan,0,0.59", "root"), 0);
  goals = WaitCommands([](const nlohmann::json& g) { return g.value("ignored", 0) == 2; });
  EXPECT_EQ(goals["received"], 3) << goals.dump();
  EXPECT_EQ(goals["ignored"], 2) << goals.dump();
  EXPECT_EQ(goals["refused"], 1) << goals.dump();
  EXPECT_NE(DaemonLog().find("reach_goal ignored: frame_id 'map' is not 'root'"), std::string::npos)
      << DaemonLog();
  EXPECT_NE(DaemonLog().find("reach_goal ignored: the point (nan, 0, 0.59) is not finite"),
            std::string::npos)
      << DaemonLog();
  EXPECT_EQ(Ask("status")["result"]["state"], state);
}

// A trajectory from the graph moves the named joints there through the limiters (the joint
// states say where they went); one beyond the limits is refused by the daemon's checks.
TEST_F(DaemonDds, AJointTrajectoryIsFollowedAndOneBeyondTheLimitsIsRefused) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(Section(domain) + "  accept_commands: true\n");
  ASSERT_EQ(PublishTrajectory(domain, "right_arm_1,right_arm_4@0.2:0.4,0.5@0.4:0.6,0.7"), 0);
  nlohmann::json counters = WaitCommands(
      [](const nlohmann::json& c) { return c.value("accepted", 0) == 1; }, "joint_trajectory");
  ASSERT_EQ(counters["accepted"], 1) << counters.dump() << DaemonLog();
  nlohmann::json status;
  const auto deadline = Clock::now() + 20s;
  while (Clock::now() < deadline) {
    status = Ask("status")["result"];
    if (status["trajectory"]["started"] == 1 && status["trajectory"]["active"] == false) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(status["state"], "HOLD") << status.dump();
  ASSERT_EQ(status["trajectory"]["started"], 1) << status.dump();
  // Where the joints went: the joint states a second later (the arm moves at most 0.5 rad/s).
  std::this_thread::sleep_for(1500ms);
  const std::vector<nlohmann::json> states =
      Listen(domain, "rt/joint_states", "joint_states", 1, 20.0);
  ASSERT_EQ(states.size(), 1u);
  const std::vector<std::string> names = states[0]["name"];
  const std::vector<double> q = states[0]["position"];
  const auto at = [&](const std::string& name) {
    return q[static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin())];
  };
  EXPECT_NEAR(at("right_arm_1"), 0.6, 1e-3);
  EXPECT_NEAR(at("right_arm_4"), 0.7, 1e-3);
  // A joint not named holds: its home is the lower limit, which the hold brings inside the
  // limits less the 3 degree margin.
  EXPECT_NEAR(at("right_arm_0"), kArmHome + 3.0 * std::numbers::pi / 180.0, 1e-9);

  ASSERT_EQ(PublishTrajectory(domain, "right_arm_1@0.5:2.0"), 0);
  counters = WaitCommands([](const nlohmann::json& c) { return c.value("refused", 0) == 1; },
                          "joint_trajectory");
  EXPECT_EQ(counters["refused"], 1) << counters.dump();
  EXPECT_NE(DaemonLog().find("cubreach/joint_trajectory (1 joints, 1 points) refused: trajectory "
                             "refused: point 0: joint 'right_arm_1' at 2.0000 rad is outside its "
                             "limits less the margin"),
            std::string::npos)
      << DaemonLog();
  EXPECT_EQ(Ask("status")["result"]["trajectory"]["started"], 1);
}

TEST_F(DaemonDds, WithDdsOffNothingIsPublished) {
  const int domain = test_support::LockDdsDomain();
  StartDaemon(fmt::format("dds:\n  enabled: false\n  domain_id: {}\n", domain));
  EXPECT_TRUE(Listen(domain, "rt/joint_states", "joint_states", 1, 3.0).empty());
  EXPECT_FALSE(Ask("status")["result"].contains("dds"));
}

}  // namespace
}  // namespace cubreach
