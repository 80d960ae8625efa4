// cubreachd and cubreach as real processes: `record start|stop` through the daemon's control
// socket on the fake backend (config/fake.yaml), `status` showing the recording, the recording
// finished when the daemon stops on SIGTERM, and `cubreach report` on the recordings it made
// (and on one with feature data, made by the recorder in this process).

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/recording.h"
#include "hal/fake/fake_robot.h"
#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;
using test_support::ExpectPlot;
using test_support::ReadText;

// Generous: the machine that runs the tests is shared and slow.
constexpr auto kDeadline = 60s;

fs::path TempDir(const std::string& name) {
  return test_support::FreshTempDir("proc", name);
}

json Ask(const fs::path& socket, const std::string& line) {
  return json::parse(SendRequest(socket, line, 10000));
}

// Asks `status` until `done` holds or the deadline passes; returns the last reply.
json StatusUntil(const fs::path& socket, const std::function<bool(const json&)>& done) {
  const auto deadline = std::chrono::steady_clock::now() + kDeadline;
  json reply;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      reply = Ask(socket, R"({"id":1,"command":"status"})");
      if (reply.value("ok", false) && done(reply["result"])) return reply;
    } catch (const std::exception&) {
      // not listening yet
    }
    std::this_thread::sleep_for(20ms);
  }
  return reply;
}

struct Daemon {
  fs::path dir;
  fs::path socket;
  fs::path recordings;
  fs::path config;
  std::unique_ptr<test_support::Process> process;

  explicit Daemon(const std::string& name) : dir(TempDir(name)) {
    socket = dir / "ctl.sock";
    recordings = dir / "recordings";
    config = dir / "cubreachd.yaml";
    // config/fake.yaml, with the socket and the recordings in the test's folder.
    std::ofstream(config) << ReadText(fs::path(CUBREACH_SOURCE_DIR) / "config" / "fake.yaml")
                          << "\ncontrol:\n  socket: " << socket.string()
                          << "\nrecording:\n  dir: " << recordings.string() << "\n";
    process = std::make_unique<test_support::Process>(
        std::vector<std::string>{CUBREACHD_EXE, "--config", config.string()}, dir / "cubreachd");
  }
  std::string log() const { return process->out() + process->err(); }
};

std::vector<std::string> Cubreach(std::initializer_list<std::string> args) {
  std::vector<std::string> argv{CUBREACH_EXE};
  argv.insert(argv.end(), args);
  return argv;
}

TEST(CubreachdRecording, RecordStartAndStopThroughTheControlSocket) {
  Daemon d("start-stop");
  ASSERT_TRUE(d.process->started());
  json status = StatusUntil(d.socket, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(status["result"]["running"], true) << status.dump() << d.log();
  EXPECT_EQ(status["result"]["recording"]["active"], false) << status.dump();

  json reply = Ask(d.socket, R"({"id":2,"command":"record","action":"stop"})");
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"], "record stop: not recording");

  reply = Ask(d.socket, R"({"id":3,"command":"record","action":"start"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump() << d.log();
  EXPECT_EQ(reply["id"], 3);
  const fs::path run = reply["result"]["dir"].get<std::string>();
  EXPECT_EQ(run.parent_path(), d.recordings);
  EXPECT_TRUE(fs::exists(run / "data" / "cycles.tsv.partial"));
  reply = Ask(d.socket, R"({"id":4,"command":"record","action":"start"})");
  EXPECT_EQ(reply["ok"], false);
  EXPECT_NE(reply["error"].get<std::string>().find("already recording"), std::string::npos);

  status = StatusUntil(d.socket, [](const json& r) {
    return r["recording"]["records_written"].get<std::uint64_t>() >= 300;
  });
  EXPECT_EQ(status["result"]["recording"]["active"], true) << status.dump();
  EXPECT_EQ(status["result"]["recording"]["dir"], run.string());
  EXPECT_GE(status["result"]["recording"]["records_written"].get<std::uint64_t>(), 300u)
      << status.dump();

  reply = Ask(d.socket, R"({"id":5,"command":"record","action":"stop"})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  const std::uint64_t written = reply["result"]["records_written"].get<std::uint64_t>();
  EXPECT_GE(written, 300u);
  EXPECT_TRUE(reply["result"]["complete"].get<bool>());
  status = StatusUntil(d.socket, [](const json&) { return true; });
  EXPECT_EQ(status["result"]["recording"]["active"], false);
  EXPECT_EQ(status["result"]["recording"]["records_written"], written);
  EXPECT_EQ(status["result"]["recording"]["records_dropped"], reply["result"]["records_dropped"]);

  EXPECT_FALSE(fs::exists(run / "data" / "cycles.tsv.partial"));
  const test_support::Tsv t = test_support::ReadTsv(run / "data" / "cycles.tsv");
  EXPECT_EQ(t.rows.size(), written);
  // Consecutive cycles, unless the writer fell behind (then the drops say how many).
  const double dropped = reply["result"]["records_dropped"].get<double>();
  EXPECT_EQ(t.rows.back()[t.col("cycle")] - t.rows.front()[t.col("cycle")] + 1,
            static_cast<double>(written) + dropped);
  const json meta = json::parse(ReadText(run / "recording.json"));
  EXPECT_TRUE(meta["complete"].get<bool>());
  EXPECT_EQ(meta["records_written"], written);
  EXPECT_EQ(meta["backend"], "fake");
  EXPECT_EQ(meta["config_file"], fs::absolute(d.config).string());

  // The report of it: joints of both groups, the loop, the state; no feature data.
  std::string out, err;
  const int code =
      test_support::Run(Cubreach({"report", run.string()}), d.dir / "report", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  for (const char* plot : {"joints-right_arm", "joints-head", "loop-timing", "state"}) {
    ExpectPlot(run / "plots" / plot);
  }
  EXPECT_FALSE(fs::exists(run / "plots" / "features.png"));
  const std::string md = ReadText(run / "report.md");
  EXPECT_NE(md.find("# cubreachd recording"), std::string::npos) << md;
  EXPECT_NE(md.find("**fake** backend"), std::string::npos) << md;
  EXPECT_NE(md.find("No feature, target or error data"), std::string::npos) << md;

  d.process->Signal(SIGTERM);
  EXPECT_EQ(d.process->Wait(kDeadline), 0) << d.log();
}

TEST(CubreachdRecording, TheCtlClientRecordsIntoAFolderAndSigtermFinishesTheRecording) {
  Daemon d("sigterm");
  json status = StatusUntil(d.socket, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(status["result"]["running"], true) << status.dump() << d.log();
  const fs::path run = d.recordings / "mine";
  std::string out, err;
  int code = test_support::Run(
      Cubreach({"ctl", "--socket", d.socket.string(), "record", "start", run.string()}),
      d.dir / "ctl-start", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  EXPECT_NE(out.find(run.string()), std::string::npos) << out;
  // `ctl ball` reaches the daemon, which has no ball of its own to move on the fake backend.
  code = test_support::Run(Cubreach({"ctl", "--socket", d.socket.string(), "ball", "aside"}),
                           d.dir / "ctl-ball", &out, &err);
  EXPECT_EQ(code, 1) << out << err;
  EXPECT_NE(err.find("cubreachd: 'ball' moves the sim backend's ball"), std::string::npos) << err;
  ASSERT_EQ(Ask(d.socket, R"({"command":"hold"})")["ok"], true);  // set-points to record
  status = StatusUntil(d.socket, [](const json& r) {
    return r["state"] == "HOLD" && r["recording"]["records_written"].get<std::uint64_t>() >= 200;
  });
  ASSERT_GE(status["result"]["recording"]["records_written"].get<std::uint64_t>(), 200u)
      << status.dump();

  // Stopped while recording: the recording is finished, not left .partial.
  d.process->Signal(SIGTERM);
  ASSERT_EQ(d.process->Wait(kDeadline), 0) << d.log();
  EXPECT_FALSE(fs::exists(run / "data" / "cycles.tsv.partial"));
  const json meta = json::parse(ReadText(run / "recording.json"));
  EXPECT_TRUE(meta["complete"].get<bool>()) << meta.dump();
  const test_support::Tsv t = test_support::ReadTsv(run / "data" / "cycles.tsv");
  EXPECT_EQ(t.rows.size(), meta["records_written"].get<std::size_t>());
  EXPECT_GE(t.rows.size(), 200u);
  // Held: the set-points are the positions measured when the hold was commanded.
  EXPECT_FALSE(std::isnan(t.rows.back()[t.col("right_arm_qref0")]));

  code = test_support::Run(Cubreach({"report", run.string()}), d.dir / "report", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  ExpectPlot(run / "plots" / "joints-right_arm");
  EXPECT_EQ(ReadText(run / "report.md").find("no set-points"), std::string::npos);
}

// `ctl trajectory FILE`: a JointTrajectory as YAML through the socket, the supervisor and the
// limiter; a file that is not one is refused at its line and key before anything is sent.
TEST(CubreachdCtl, TrajectoryFromAFileIsFollowedAndABadFileNamesItsLineAndKey) {
  Daemon d("ctl-trajectory");
  json status = StatusUntil(d.socket, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(status["result"]["running"], true) << status.dump() << d.log();
  const fs::path file = d.dir / "move.yaml";
  std::ofstream(file) << "joint_names: [right_arm_1]\npoints:\n"
                         "  - {positions: [0.2], time_from_start_s: 0.2}\n"
                         "  - {positions: [0.1], velocities: [0], time_from_start_s: 0.4}\n";
  std::string out, err;
  int code = test_support::Run(
      Cubreach({"ctl", "--socket", d.socket.string(), "trajectory", file.string()}),
      d.dir / "ctl-trajectory", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  EXPECT_NE(out.find("\"HOLD\""), std::string::npos) << out;
  status = StatusUntil(d.socket, [](const json& r) {
    return r["trajectory"]["started"] == 1 && r["trajectory"]["active"] == false;
  });
  EXPECT_EQ(status["result"]["trajectory"]["started"], 1) << status.dump();
  EXPECT_EQ(status["result"]["trajectory"]["active"], false) << status.dump();

  code = test_support::Run(Cubreach({"ctl", "--socket", d.socket.string(), "trajectory",
                                     file.string(), "--start-in", "61"}),
                           d.dir / "ctl-later", &out, &err);
  EXPECT_EQ(code, 1) << out << err;
  EXPECT_NE(err.find("at most 60"), std::string::npos) << err;

  const fs::path bad = d.dir / "bad.yaml";
  std::ofstream(bad) << "joint_names: [right_arm_1]\npoints:\n  - {positions: [0.2]}\n";
  code = test_support::Run(
      Cubreach({"ctl", "--socket", d.socket.string(), "trajectory", bad.string()}),
      d.dir / "ctl-bad", &out, &err);
  EXPECT_EQ(code, 2) << out << err;
  EXPECT_NE(err.find("bad.yaml:3"), std::string::npos) << err;
  EXPECT_NE(err.find("time_from_start_s"), std::string::npos) << err;
  status = StatusUntil(d.socket, [](const json& r) { return r["running"] == true; });
  EXPECT_EQ(status["result"]["trajectory"]["started"], 1) << "nothing more was sent";
}

// Complete lines of a table being written (a killed writer may leave half a last line).
std::size_t CompleteRows(const fs::path& table) {
  const std::string text = ReadText(table);
  std::size_t rows = 0;
  for (std::size_t begin = 0, end; (end = text.find('\n', begin)) != std::string::npos;
       begin = end + 1) {
    rows += text[begin] != '#';
  }
  return rows;
}

TEST(CubreachdRecording, AKilledDaemonLeavesThePartialRecordingWhichTheReportPlots) {
  Daemon d("killed");
  json status = StatusUntil(d.socket, [](const json& r) { return r["running"] == true; });
  ASSERT_EQ(status["result"]["running"], true) << status.dump() << d.log();
  const fs::path run = d.recordings / "crash";
  json reply =
      Ask(d.socket, R"({"command":"record","action":"start","dir":")" + run.string() + R"("})");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  status = StatusUntil(d.socket, [](const json& r) {
    return r["recording"]["records_written"].get<std::uint64_t>() >= 300;
  });
  const std::uint64_t written = status["result"]["recording"]["records_written"];
  ASSERT_GE(written, 300u) << status.dump();
  // The rows reach the file while recording (in blocks), not only at stop.
  const fs::path partial = run / "data" / "cycles.tsv.partial";
  const auto deadline = std::chrono::steady_clock::now() + kDeadline;
  while (CompleteRows(partial) < written && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_GE(CompleteRows(partial), written);

  d.process->Signal(SIGKILL);
  ASSERT_EQ(d.process->Wait(kDeadline), 128 + SIGKILL);
  EXPECT_GE(CompleteRows(partial), written) << "rows written before the crash are kept";
  EXPECT_FALSE(fs::exists(run / "data" / "cycles.tsv"));
  EXPECT_FALSE(json::parse(ReadText(run / "recording.json"))["complete"].get<bool>());

  std::string out, err;
  const int code =
      test_support::Run(Cubreach({"report", run.string()}), d.dir / "report", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  ExpectPlot(run / "plots" / "joints-right_arm");
  ExpectPlot(run / "plots" / "loop-timing");
  EXPECT_NE(err.find("the recording was not finished"), std::string::npos) << err;
  const std::string md = ReadText(run / "report.md");
  EXPECT_NE(md.find("**The recording is not complete.**"), std::string::npos) << md;
  EXPECT_NE(md.find("cycles.tsv.partial"), std::string::npos) << md;
}

TEST(CubreachdRecording, TheReportOfARecordingWithFeaturesPlotsThem) {
  const fs::path run = TempDir("features") / "run";
  {
    hal::fake::FakeRobot robot{hal::fake::FakeRobotOptions{}};
    std::vector<hal::JointGroup*> groups;
    for (const std::string& name : robot.joint_group_names())
      groups.push_back(robot.joint_group(name));
    DaemonCycle cycle(groups, control::FaultMonitorConfig{}, nullptr);
    RecordingSetup setup;
    setup.backend = "fake";
    setup.dir = run.parent_path();
    DaemonRecorder recorder(groups, setup);
    recorder.Start(run);
    ActivitySample s;
    for (std::uint64_t n = 0; n < 300; ++n) {
      // Features converging on their targets.
      const double a = std::exp(-static_cast<double>(n) / 60.0);
      for (std::size_t i = 0; i < kNumRecordedFeatures; ++i) {
        s.targets[i] = 100.0 + 10.0 * static_cast<double>(i);
        s.features[i] = s.targets[i] + 40.0 * a * (i % 2 == 0 ? 1.0 : -1.0);
        s.errors[i] = s.targets[i] - s.features[i];
      }
      rt::CycleInfo info;
      info.cycle = n;
      info.period_ns = 1'000'000;
      info.deadline_ns = static_cast<std::int64_t>(n) * info.period_ns;
      info.wake_ns = info.deadline_ns + 10'000;
      cycle.Run(info);
      // The writer thread drains as in the daemon; the test waits when it falls behind.
      while (recorder.Status()["records_written"].get<std::uint64_t>() + 1000 < n) {
        std::this_thread::sleep_for(1ms);
      }
      recorder.Record(info, cycle, info.wake_ns + 50'000, &s);
    }
    recorder.Stop();
  }
  std::string out, err;
  const int code = test_support::Run(Cubreach({"report", run.string()}),
                                     run.parent_path() / "report", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  ExpectPlot(run / "plots" / "features");
  ExpectPlot(run / "plots" / "errors");
  EXPECT_EQ(ReadText(run / "report.md").find("No feature"), std::string::npos);
}

}  // namespace
}  // namespace cubreach::daemon
