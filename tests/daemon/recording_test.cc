// The daemon's recorder on the fake backend: one row per cycle with the joints as the cycle
// read them, the hold set-points once commanded, NaN features until there are some, the
// loop's timing; recording.json says what the columns are and, at stop, that it is complete.
// Recording never allocates in the loop.

#include "apps/cubreachd/recording.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "hal/fake/fake_robot.h"
#include "ros2/cdr.h"
#include "ros2/mcap_reader.h"
#include "ros2/messages.h"
#include "rt/clock.h"
#include "tests/support/allocation_counter.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

fs::path TempDir(const std::string& name) {
  const fs::path dir = test_support::FreshTempDir("recording", name);
  fs::remove(dir);  // Start makes it
  return dir;
}

struct Rig {
  hal::fake::FakeRobot robot{hal::fake::FakeRobotOptions{}};
  hal::fake::FakeJointGroup* arm{robot.fake_group("right_arm")};
  std::vector<hal::JointGroup*> groups;
  std::uint64_t next_cycle{0};
  static constexpr std::int64_t kPeriod = 1'000'000;

  Rig() {
    for (const std::string& name : robot.joint_group_names()) {
      groups.push_back(robot.joint_group(name));
      groups.back()->Enable();
    }
  }
  // The arm somewhere new at every cycle, so that each row has its own values.
  std::vector<double> PoseAt(std::uint64_t cycle) const {
    std::vector<double> q(7);
    for (std::size_t j = 0; j < q.size(); ++j) q[j] = 0.01 * static_cast<double>(cycle) + 0.1 * j;
    return q;
  }
  void Cycle(DaemonCycle& cycle, DaemonRecorder& recorder,
             const ActivitySample* features = nullptr) {
    arm->SetPositions(PoseAt(next_cycle));
    rt::CycleInfo info;
    info.cycle = next_cycle++;
    info.period_ns = kPeriod;
    info.deadline_ns = 5'000'000'000 + static_cast<std::int64_t>(info.cycle) * kPeriod;
    info.wake_ns = info.deadline_ns + 20'000;  // 20 µs late
    cycle.Run(info);
    robot.Step(kPeriod);
    // Cycle 3 "took" 1.5 periods: it overran.
    const std::int64_t end = info.wake_ns + (info.cycle == 3 ? 3 * kPeriod / 2 : 100'000);
    recorder.Record(info, cycle, end, features);
  }
  static RecordingSetup Setup(const fs::path& dir, int every = 1) {
    RecordingSetup setup;
    setup.dir = dir;
    setup.every_n_cycles = every;
    setup.backend = "fake";
    setup.config_file = "/etc/cubreach/test.yaml";
    setup.period_s = 0.001;
    setup.writer.writer_thread = false;  // the test drains
    return setup;
  }
};

control::FaultMonitorConfig MonitorConfig() {
  control::FaultMonitorConfig config;
  config.overrun_streak = 1000;
  return config;
}

TEST(DaemonRecorder, ColumnsNameEveryJointOfEveryGroupAndTheTimings) {
  Rig rig;
  DaemonRecorder recorder(rig.groups, Rig::Setup(TempDir("columns")));
  const std::vector<std::string>& c = recorder.columns();
  ASSERT_EQ(c.size(), 4 + 3 * (6 + 7) + 3 * kNumRecordedFeatures + 1 + 3 + 3 * kNumRecordedMarkers +
                          kNumCyclePhases + 4);
  EXPECT_EQ(c[0], "cycle");
  EXPECT_EQ(c[1], "t_s");
  EXPECT_EQ(c[4], "head_q0");
  EXPECT_EQ(c[4 + 18], "right_arm_q0");
  EXPECT_EQ(c[4 + 18 + 7 + 7 + 6], "right_arm_qref6");
  EXPECT_EQ(c[4 + 39], "m0_l_u");
  EXPECT_EQ(c[4 + 39 + 3], "m0_r_v");
  EXPECT_EQ(c[4 + 39 + kNumRecordedFeatures], "m0_l_u_target");
  const std::size_t frame = 4 + 39 + 3 * kNumRecordedFeatures;
  EXPECT_EQ(c[frame], "new_frame");
  EXPECT_EQ(c[frame + 1], "ball_x");
  EXPECT_EQ(c[frame + 4], "m0_x");
  EXPECT_EQ(c[frame + 3 + 3 * kNumRecordedMarkers], "m4_z");
  EXPECT_EQ(c.back(), "missed_periods");
  EXPECT_EQ(recorder.units().size(), c.size());
}

TEST(DaemonRecorder, OneRowPerCycleWithJointsSetPointsNaNFeaturesAndTimings) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("rows");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir));
  EXPECT_FALSE(recorder.Status()["active"].get<bool>());
  rig.Cycle(cycle, recorder);  // not recording: no row
  const nlohmann::json started = recorder.Start(dir);
  EXPECT_TRUE(started["active"].get<bool>());
  ASSERT_TRUE(fs::exists(dir / "recording.json"));
  EXPECT_FALSE(
      nlohmann::json::parse(std::ifstream(dir / "recording.json"))["complete"].get<bool>());
  EXPECT_TRUE(fs::exists(dir / "data" / "cycles.tsv.partial"));

  std::uint64_t hold_id = 0;
  constexpr int kCycles = 40;
  for (int i = 0; i < kCycles; ++i) {
    if (i == 20) hold_id = cycle.Submit(Trigger::kHold);  // decided by the 21st
    rig.Cycle(cycle, recorder);
  }
  ASSERT_TRUE(cycle.TakeDecision(hold_id));
  const nlohmann::json stopped = recorder.Stop(/*loop_running=*/false);
  EXPECT_EQ(stopped["records_written"], kCycles);
  EXPECT_EQ(stopped["records_dropped"], 0);
  EXPECT_TRUE(stopped["complete"].get<bool>());
  EXPECT_FALSE(fs::exists(dir / "data" / "cycles.tsv.partial"));

  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  EXPECT_EQ(t.columns, recorder.columns());
  ASSERT_EQ(t.rows.size(), static_cast<std::size_t>(kCycles));
  const std::size_t q0 = t.col("right_arm_q0"), ref0 = t.col("right_arm_qref0");
  for (std::size_t k = 0; k < t.rows.size(); ++k) {
    const std::vector<double>& row = t.rows[k];
    const std::uint64_t n = k + 1;  // cycle 0 was not recorded
    EXPECT_EQ(row[t.col("cycle")], static_cast<double>(n));
    EXPECT_NEAR(row[t.col("t_s")], 0.001 * static_cast<double>(k), 1e-12);
    const std::vector<double> pose = rig.PoseAt(n);
    for (std::size_t j = 0; j < 7; ++j) EXPECT_EQ(row[q0 + j], pose[j]) << "cycle " << n;
    EXPECT_TRUE(std::isnan(row[t.col("m2_r_v")]));
    EXPECT_TRUE(std::isnan(row[t.col("m4_l_u_error")]));
    EXPECT_NEAR(row[t.col("wake_latency_us")], 20.0, 1e-9);
    EXPECT_NEAR(row[t.col("compute_us")], n == 3 ? 1500.0 : 100.0, 1e-9);
    EXPECT_EQ(row[t.col("overrun")], n == 3 ? 1.0 : 0.0);
  }
  // Idle (no set-point) until the hold at cycle 21, then its positions, measured in that cycle.
  EXPECT_TRUE(std::isnan(t.rows[0][ref0]));
  EXPECT_TRUE(std::isnan(t.rows[19][ref0]));
  EXPECT_EQ(t.rows[39][ref0], rig.PoseAt(21)[0]);
  EXPECT_EQ(t.rows[20][t.col("state")], static_cast<double>(SupervisorState::kHold));
  EXPECT_EQ(t.rows[0][t.col("state")], static_cast<double>(SupervisorState::kIdle));

  const nlohmann::json meta = nlohmann::json::parse(std::ifstream(dir / "recording.json"));
  EXPECT_TRUE(meta["complete"].get<bool>());
  EXPECT_EQ(meta["records_written"], kCycles);
  EXPECT_EQ(meta["backend"], "fake");
  EXPECT_EQ(meta["config_file"], "/etc/cubreach/test.yaml");
  EXPECT_EQ(meta["columns"].size(), t.columns.size());
  EXPECT_EQ(meta["columns"][t.col("right_arm_qd0")]["unit"], "rad/s");
  EXPECT_TRUE(meta["columns"][ref0]["has_data"].get<bool>());
  EXPECT_FALSE(meta["columns"][t.col("m0_l_u")]["has_data"].get<bool>());
  EXPECT_EQ(meta["groups"][1]["name"], "right_arm");
  EXPECT_EQ(meta["state_names"][static_cast<int>(SupervisorState::kHold)], "HOLD");
}

TEST(DaemonRecorder, FeaturesTargetsAndErrorsWhenTheCycleHasThem) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("features");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir));
  recorder.Start(dir);
  ActivitySample sample;
  for (std::size_t i = 0; i < kNumRecordedFeatures; ++i) {
    sample.features[i] = 100.0 + static_cast<double>(i);
    sample.targets[i] = 150.0;
    sample.errors[i] = 150.0 - sample.features[i];
  }
  for (int i = 0; i < 5; ++i) rig.Cycle(cycle, recorder, &sample);
  recorder.Stop(/*loop_running=*/false);
  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), 5u);
  EXPECT_EQ(t.rows[4][t.col("m1_r_u")], 100.0 + control::FeatureIndex(1, control::kUR));
  EXPECT_EQ(t.rows[4][t.col("m1_r_u_target")], 150.0);
  EXPECT_EQ(t.rows[4][t.col("m1_r_u_error")],
            150.0 - 100.0 - control::FeatureIndex(1, control::kUR));
}

// The reach controls some markers' features only; the others' targets are 0.0 in the
// controller's record, which is no point: the recording has NaN for their targets and errors
// (else the report drew crosses at (0, 0) and added the estimates themselves to the RMS).
TEST(DaemonRecorder, FeaturesTheTaskDoesNotControlHaveNaNTargetsAndErrors) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("uncontrolled");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir));
  recorder.Start(dir);
  control::TelemetryRecord record;
  for (std::size_t i = 0; i < kNumRecordedFeatures; ++i) {
    record.estimate[i] = 200.0 + static_cast<double>(i);
    record.target[i] = 0.0;
    record.weights[i] = 0.0;
  }
  for (int f = 0; f < control::kFeaturesPerMarker; ++f) {
    const auto palm = static_cast<std::size_t>(control::FeatureIndex(0, f));
    const auto back = static_cast<std::size_t>(control::FeatureIndex(2, f));
    record.target[palm] = 300.0;
    record.weights[palm] = 1.0;
    record.target[back] = 310.0;
    record.weights[back] = 0.25;  // a secondary target
  }
  ActivitySample sample;
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  SampleTelemetry(record, &sample);
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
  rig.Cycle(cycle, recorder, &sample);
  recorder.Stop(/*loop_running=*/false);
  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), 1u);
  const std::vector<double>& row = t.rows[0];
  const double palm_u = 200.0 + control::FeatureIndex(0, control::kUL);
  EXPECT_EQ(row[t.col("m0_l_u")], palm_u);
  EXPECT_EQ(row[t.col("m0_l_u_target")], 300.0);
  EXPECT_EQ(row[t.col("m0_l_u_error")], 300.0 - palm_u);
  EXPECT_EQ(row[t.col("m2_r_v_target")], 310.0);
  for (const char* unused : {"m1_l_u", "m1_r_v", "m3_l_v", "m4_r_u"}) {
    EXPECT_FALSE(std::isnan(row[t.col(unused)])) << unused << ": the estimate is recorded";
    EXPECT_TRUE(std::isnan(row[t.col(std::string(unused) + "_target")])) << unused;
    EXPECT_TRUE(std::isnan(row[t.col(std::string(unused) + "_error")])) << unused;
  }
}

// A frame's ball and markers: in the first row whose record has the frame (a record stays the
// controller's latest for several cycles), in the table and in the MCAP file as PointStamped
// messages on /cubreach/ball and /cubreach/markers/<name>, stamped like that row's joints.
TEST(DaemonRecorder, AFramesBallAndMarkersAreRecordedOnceInTheTableAndTheMcapFile) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("frames");
  RecordingSetup setup = Rig::Setup(dir);
  setup.marker_names = {"palm", "back", "fingertips", "thumb_side", "little_side"};
  DaemonRecorder recorder(rig.groups, setup);
  recorder.Start(dir);
  ActivitySample sample;
  sample.features.fill(std::nan(""));
  sample.targets = sample.errors = sample.features;
  sample.ball = {0.1, -0.2, 0.3};
  for (std::size_t m = 0; m < kNumRecordedMarkers; ++m) {
    sample.markers[m] = {0.01 * static_cast<double>(m), 0.5, -0.25};
  }
  sample.markers[2].fill(std::nan(""));  // unseen
  sample.new_frame = true;
  sample.record_cycle = 7;
  rig.Cycle(cycle, recorder, &sample);  // row 0: the frame
  rig.Cycle(cycle, recorder, &sample);  // row 1: the same record again
  sample.new_frame = false;
  sample.record_cycle = 8;
  sample.ball.fill(std::nan(""));       // the ball lost
  rig.Cycle(cycle, recorder, &sample);  // row 2: no frame
  recorder.Stop(/*loop_running=*/false);

  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), 3u);
  EXPECT_EQ(t.rows[0][t.col("new_frame")], 1.0);
  EXPECT_EQ(t.rows[1][t.col("new_frame")], 0.0);
  EXPECT_EQ(t.rows[2][t.col("new_frame")], 0.0);
  EXPECT_EQ(t.rows[0][t.col("ball_y")], -0.2);
  EXPECT_EQ(t.rows[1][t.col("ball_y")], -0.2) << "the estimate, in every row";
  EXPECT_TRUE(std::isnan(t.rows[2][t.col("ball_y")]));
  EXPECT_EQ(t.rows[0][t.col("m4_x")], 0.04);
  EXPECT_TRUE(std::isnan(t.rows[0][t.col("m2_x")]));
  EXPECT_TRUE(std::isnan(t.rows[1][t.col("m4_x")])) << "a frame is recorded once";

  // The MCAP file, read back; the stamps are those of the rows' /joint_states.
  std::map<std::string, std::vector<ros2::PointStamped>> points;
  std::vector<ros2::Time> joint_stamps;
  ros2::McapReader reader(dir / "data" / "recording.mcap");
  reader.ReadMessages([&](const ros2::McapMessage& message) {
    if (message.channel->topic == "/joint_states") {
      joint_stamps.push_back(ros2::Decode<ros2::JointState>(message.data).header.stamp);
    } else if (message.schema != nullptr &&
               message.schema->name == "geometry_msgs/msg/PointStamped") {
      points[message.channel->topic].push_back(ros2::Decode<ros2::PointStamped>(message.data));
    }
  });
  ASSERT_EQ(joint_stamps.size(), 3u);
  ASSERT_EQ(points["/cubreach/ball"].size(), 1u);
  const ros2::PointStamped& ball = points["/cubreach/ball"][0];
  EXPECT_EQ(ball.header.frame_id, "root");
  EXPECT_EQ(ball.header.stamp, joint_stamps[0]);
  EXPECT_EQ(ball.point.x, 0.1);
  EXPECT_EQ(ball.point.z, 0.3);
  for (std::size_t m = 0; m < kNumRecordedMarkers; ++m) {
    const std::vector<ros2::PointStamped>& marker =
        points["/cubreach/markers/" + setup.marker_names[m]];
    ASSERT_EQ(marker.size(), m == 2 ? 0u : 1u) << setup.marker_names[m];
    if (m == 2) continue;
    EXPECT_EQ(marker[0].header.stamp, joint_stamps[0]);
    EXPECT_EQ(marker[0].point.x, 0.01 * static_cast<double>(m));
    EXPECT_EQ(marker[0].point.y, 0.5);
  }
}

// While an activity runs the daemon commands no posture: the set-points recorded are the
// controller's (its telemetry, as main passes it); the daemon's hold's take precedence.
TEST(DaemonRecorder, SetPointsAreTheControllersWhileItCommandsAndTheHoldsAfter) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("controller-setpoints");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir));
  recorder.Start(dir);
  ActivitySample sample;
  sample.features.fill(std::nan(""));
  sample.targets = sample.errors = sample.features;
  for (std::size_t j = 0; j < sample.arm_command.size(); ++j) sample.arm_command[j] = 0.5 + 0.1 * j;
  for (std::size_t j = 0; j < sample.head_command.size(); ++j) sample.head_command[j] = -0.2 * j;
  rig.Cycle(cycle, recorder, &sample);  // not commanding: nothing commanded yet
  sample.commanding = true;
  rig.Cycle(cycle, recorder, &sample);
  const std::uint64_t hold_id = cycle.Submit(Trigger::kHold);
  rig.Cycle(cycle, recorder, &sample);  // the hold decided: the daemon's set-points
  ASSERT_TRUE(cycle.TakeDecision(hold_id));
  recorder.Stop(/*loop_running=*/false);
  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), 3u);
  const std::size_t arm = t.col("right_arm_qref0"), head = t.col("head_qref0");
  for (std::size_t j = 0; j < 7; ++j) EXPECT_TRUE(std::isnan(t.rows[0][arm + j])) << j;
  for (std::size_t j = 0; j < 7; ++j) EXPECT_EQ(t.rows[1][arm + j], sample.arm_command[j]) << j;
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(t.rows[1][head + j], sample.head_command[j]) << j;
  for (std::size_t j = 0; j < 7; ++j) EXPECT_EQ(t.rows[2][arm + j], rig.PoseAt(2)[j]) << j;
}

TEST(DaemonRecorder, EveryNthCycleFromTheFirstRecordedOne) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("every");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir, 4));
  for (int i = 0; i < 3; ++i) rig.Cycle(cycle, recorder);
  recorder.Start(dir);
  for (int i = 0; i < 10; ++i) rig.Cycle(cycle, recorder);
  recorder.Stop(/*loop_running=*/false);
  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), 3u);  // cycles 3, 7, 11
  EXPECT_EQ(t.rows[1][t.col("cycle")], 7.0);
  EXPECT_NEAR(t.rows[2][t.col("t_s")], 0.008, 1e-12);
}

TEST(DaemonRecorder, RecordNeverAllocates) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("alloc");
  RecordingSetup setup = Rig::Setup(dir);
  setup.writer.writer_thread = true;  // as in the daemon, draining meanwhile
  DaemonRecorder recorder(rig.groups, setup);
  recorder.Start(dir);
  // The pose vectors are made outside the count; the cycle and the record inside.
  std::vector<std::vector<double>> poses;
  for (std::uint64_t n = 0; n < 200; ++n) poses.push_back(rig.PoseAt(n));
  rt::CycleInfo info;
  info.period_ns = Rig::kPeriod;
  auto one = [&](std::uint64_t n) {
    info.cycle = n;
    info.deadline_ns = static_cast<std::int64_t>(n) * Rig::kPeriod;
    info.wake_ns = info.deadline_ns;
    cycle.Run(info);
    rig.robot.Step(Rig::kPeriod);
    recorder.Record(info, cycle, info.wake_ns + 1000);
  };
  one(0);
  const std::uint64_t id = cycle.Submit(Trigger::kHold);
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  for (std::uint64_t n = 1; n < 200; ++n) one(n);
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
  ASSERT_TRUE(cycle.TakeDecision(id));
  const nlohmann::json stopped = recorder.Stop(/*loop_running=*/false);
  EXPECT_EQ(stopped["records_written"].get<std::uint64_t>() +
                stopped["records_dropped"].get<std::uint64_t>(),
            200u);
}

// Issue 16: a folder name holding a NUL gave a message cut at the NUL and left an empty folder
// (the name's part before the NUL) behind. A name with a control character is refused, shown
// escaped, before anything is made.
TEST(DaemonRecorder, StartRefusesANameWithAControlCharacterBeforeMakingAnything) {
  Rig rig;
  const fs::path base = TempDir("control-characters");
  DaemonRecorder recorder(rig.groups, Rig::Setup(base / "by-time"));
  Request start;
  start.id = 4;
  start.command = Command::kRecord;
  start.record_start = true;
  for (const std::string& name :
       {std::string("run\0after", 9), std::string("run\nafter"), std::string("run\x1b[2Jafter"),
        std::string("run\x7f"
                    "after"),
        (base / "by-time" / std::string("run\0after", 9)).string()}) {
    start.dir = name;
    const nlohmann::json refused = recorder.Handle(start);
    ASSERT_EQ(refused["ok"], false) << refused.dump();
    const std::string error = refused["error"].get<std::string>();
    EXPECT_EQ(error.find_first_of(std::string("\0\n\x1b\x7f", 4)), std::string::npos)
        << "the name is shown escaped: " << refused.dump();
    EXPECT_NE(error.find("control character"), std::string::npos) << error;
    EXPECT_NE(error.find("run\\x"), std::string::npos) << error;
    EXPECT_NE(error.find("after"), std::string::npos) << "not cut at the NUL: " << error;
    EXPECT_FALSE(recorder.recording());
  }
  EXPECT_FALSE(fs::exists(base / "by-time")) << "nothing was made";
}

TEST(DaemonRecorder, StartRefusesAFolderInUseAndStopWhenNotRecording) {
  Rig rig;
  const fs::path base = TempDir("refusals");
  DaemonRecorder recorder(rig.groups, Rig::Setup(base / "by-time"));
  Request stop;
  stop.id = 3;
  stop.command = Command::kRecord;
  stop.record_start = false;
  const nlohmann::json refused = recorder.Handle(stop);
  EXPECT_EQ(refused["ok"], false);
  EXPECT_EQ(refused["error"], "record stop: not recording");

  fs::create_directories(base / "by-time" / "used");
  std::ofstream(base / "by-time" / "used" / "file") << "x";
  Request start;
  start.command = Command::kRecord;
  start.dir = "used";  // relative: inside recording.dir
  const nlohmann::json in_use = recorder.Handle(start);
  EXPECT_EQ(in_use["ok"], false);
  EXPECT_NE(in_use["error"].get<std::string>().find("is not an empty folder"), std::string::npos)
      << in_use.dump();
  // Only inside recording.dir, whichever way the folder is spelt.
  for (const fs::path& outside :
       {base / "elsewhere", base / "by-time" / ".." / "escaped", fs::path("../escaped")}) {
    start.dir = outside.string();
    const nlohmann::json refused_dir = recorder.Handle(start);
    EXPECT_EQ(refused_dir["ok"], false) << outside;
    EXPECT_NE(refused_dir["error"].get<std::string>().find("is not inside recording.dir"),
              std::string::npos)
        << refused_dir.dump();
  }
  EXPECT_FALSE(fs::exists(base / "elsewhere"));
  EXPECT_FALSE(fs::exists(base / "escaped"));

  // Without a folder: a new one under recording.dir, named by time; a second start is refused.
  start.dir.clear();
  const nlohmann::json ok = recorder.Handle(start);
  ASSERT_EQ(ok["ok"], true) << ok.dump();
  const fs::path made = ok["result"]["dir"].get<std::string>();
  EXPECT_EQ(made.parent_path(), fs::absolute(base / "by-time"));
  EXPECT_EQ(made.filename().string().size(), std::string("20261217-050000").size());
  EXPECT_EQ(recorder.Handle(start)["ok"], false);
  EXPECT_EQ(recorder.Status()["dir"], made.string());
  EXPECT_TRUE(recorder.Status()["active"].get<bool>());
  EXPECT_EQ(recorder.Handle(stop)["ok"], true);
  EXPECT_FALSE(recorder.Status()["active"].get<bool>());
}

// Each row has the time of each phase of its cycle, as the cycle measured it: none negative,
// and together no longer than the cycle's work (compute_us, from its wake-up to the row).
TEST(DaemonRecorder, EachRowHasItsCyclesPhaseTimesWithinItsWork) {
  Rig rig;
  DaemonCycle cycle(rig.groups, MonitorConfig(), nullptr);
  const fs::path dir = TempDir("phases");
  DaemonRecorder recorder(rig.groups, Rig::Setup(dir));
  cycle.AttachRobot(&rig.robot);
  cycle.AttachObserver(&recorder);  // the cycle's telemetry phase records the row
  recorder.Start(dir);
  constexpr int kCycles = 30;
  for (int i = 0; i < kCycles; ++i) {
    if (i == 10) (void)cycle.Submit(Trigger::kHold);  // some posture work too
    rt::CycleInfo info;
    info.cycle = rig.next_cycle++;
    info.period_ns = Rig::kPeriod;
    info.wake_ns = rt::MonotonicNanos();  // as the loop stamps its wake-up
    info.deadline_ns = info.wake_ns;
    cycle.Run(info);
  }
  recorder.Stop(/*loop_running=*/false);
  const test_support::Tsv t = test_support::ReadTsv(dir / "data" / "cycles.tsv");
  ASSERT_EQ(t.rows.size(), static_cast<std::size_t>(kCycles));
  const std::size_t compute = t.col("compute_us");
  for (const std::vector<double>& row : t.rows) {
    double sum = 0.0;
    for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
      const std::string name = std::string("phase_") + ToString(static_cast<CyclePhase>(p)) + "_us";
      const double us = row[t.col(name)];
      ASSERT_TRUE(std::isfinite(us)) << name;
      EXPECT_GE(us, 0.0) << name;
      sum += us;
    }
    EXPECT_GT(sum, 0.0) << "measured";
    EXPECT_LE(sum, row[compute] + 1e-3) << "the phases within the cycle's work";
  }
}

}  // namespace
}  // namespace cubreach::daemon
