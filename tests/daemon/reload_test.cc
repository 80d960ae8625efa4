// Reloading the daemon's config: the tunables (safety:, limits:, the controller's gains and α
// schedule) reach the running loop all at once between two cycles; a bad file keeps the
// running config and says file, line and key; the other keys need a restart and say so. The
// vision thresholds' reload is tested on the simulator (sim_activities_process_test.cc).

#include "apps/cubreachd/reload.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <map>
#include <optional>
#include <vector>

#include "apps/cubreachd/activities.h"
#include "hal/fake/fake_robot.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::daemon {
namespace {

using namespace std::chrono_literals;

std::string Config(const std::string& extra, double period_s = 0.001) {
  return "loop:\n  period_s: " + std::to_string(period_s) +
         "\n"
         "realtime:\n  priority: 0\n"
         "robot:\n  backend: fake\n  options:\n    groups:\n"
         "      right_arm: {num_joints: 7, min_position: -0.5, max_position: 0.5}\n"
         "control:\n  socket: /tmp/cubreach-reload-test.sock\n" +
         extra;
}

class ReloadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    app::RegisterBackends();
    dir_ = std::filesystem::temp_directory_path() /
           ("cubreach-reload-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    file_ = dir_ / "cubreachd.yaml";
    Write(Config("safety:\n  overrun_streak: 5\n"));
  }
  void TearDown() override {
    StopLoop();
    std::filesystem::remove_all(dir_);
  }
  void Write(const std::string& text) { std::ofstream(file_) << text; }

  // The daemon's pieces: the cycle on the fake robot, run by a loop on its own thread.
  void StartLoop(const app::DaemonConfig& config) {
    robot_ = std::make_unique<hal::fake::FakeRobot>(
        hal::fake::FakeRobotOptions{{{"right_arm", {7, -0.5, 0.5, 1.0, 0.02}}}, false});
    std::vector<hal::JointGroup*> groups{robot_->joint_group("right_arm")};
    cycle_ = std::make_unique<DaemonCycle>(groups, TunablesOf(config), nullptr);
    loop_ = std::make_unique<rt::Loop>(rt::LoopConfig{0.001, rt::OverrunPolicy::kSkipMissed});
    thread_ = std::thread([this] {
      loop_->Run([this](const rt::CycleInfo& info) {
        rt::CycleInfo on_time = info;
        on_time.missed_periods = 0;  // a loaded test machine is not what this is about
        cycle_->Run(on_time);
      });
    });
  }
  void StopLoop() {
    if (loop_) loop_->Stop();
    if (thread_.joinable()) thread_.join();
  }

  std::filesystem::path dir_;
  std::filesystem::path file_;
  std::unique_ptr<hal::fake::FakeRobot> robot_;
  std::unique_ptr<DaemonCycle> cycle_;
  std::unique_ptr<rt::Loop> loop_;
  std::thread thread_;
};

bool Contains(const nlohmann::json& list, const std::string& item) {
  for (const auto& entry : list) {
    if (entry == item) return true;
  }
  return false;
}

TEST_F(ReloadTest, PlanSeparatesTheTunablesFromTheKeysThatNeedARestart) {
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  Write(Config(
      "safety:\n  overrun_streak: 7\n  safe_state: idle\nlimits:\n  max_velocity_deg_s: 20\n",
      0.002));
  const ReloadPlan plan = PlanReload(file_, running);
  EXPECT_EQ(plan.next.safety.overrun_streak, 7);
  EXPECT_EQ(plan.next.safety.safe_state, control::SafeStateAction::kIdle);
  EXPECT_DOUBLE_EQ(plan.next.limits.max_velocity_deg_s, 20.0);
  EXPECT_DOUBLE_EQ(plan.next.loop.period_s, 0.001) << "a restart key is not applied";
  ASSERT_EQ(plan.needs_restart.size(), 1u) << ::testing::PrintToString(plan.needs_restart);
  EXPECT_EQ(plan.needs_restart[0], "loop.period_s changed: needs a restart");
  ASSERT_EQ(plan.changed.size(), 3u) << ::testing::PrintToString(plan.changed);
  EXPECT_EQ(plan.changed[0], "limits.max_velocity_deg_s: 60 -> 20");
  EXPECT_EQ(plan.changed[1], "safety.overrun_streak: 5 -> 7");
  EXPECT_EQ(plan.changed[2], "safety.safe_state: hold -> idle");

  // The backend's options need a restart too.
  Write(
      "loop:\n  period_s: 0.001\nrealtime:\n  priority: 0\n"
      "robot:\n  backend: fake\n  options:\n    groups:\n"
      "      right_arm: {num_joints: 6, min_position: -0.5, max_position: 0.5}\n"
      "control:\n  socket: /tmp/other.sock\nsafety:\n  overrun_streak: 5\n");
  const ReloadPlan other = PlanReload(file_, running);
  EXPECT_TRUE(other.changed.empty()) << ::testing::PrintToString(other.changed);
  EXPECT_NE(std::find(other.needs_restart.begin(), other.needs_restart.end(),
                      "robot.options.groups.right_arm.num_joints changed: needs a restart"),
            other.needs_restart.end())
      << ::testing::PrintToString(other.needs_restart);
  EXPECT_NE(std::find(other.needs_restart.begin(), other.needs_restart.end(),
                      "control.socket changed: needs a restart"),
            other.needs_restart.end());
}

TEST_F(ReloadTest, ATunableReachesTheRunningLoopAndTheStatus) {
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  StartLoop(running);
  Reloader reloader(file_, running, cycle_.get());
  Write(Config("safety:\n  overrun_streak: 7\nlimits:\n  max_velocity_deg_s: 20\n", 0.002));
  const nlohmann::json reply = reloader.Reload(4, 5000ms);
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["id"], 4);
  EXPECT_EQ(reply["result"]["generation"], 1);
  EXPECT_TRUE(Contains(reply["result"]["changed"], "safety.overrun_streak: 5 -> 7"))
      << reply.dump();
  EXPECT_TRUE(Contains(reply["result"]["needs_restart"], "loop.period_s changed: needs a restart"))
      << reply.dump();
  const DaemonStatus s = cycle_->status();
  EXPECT_EQ(s.tunables_generation, 1u);
  EXPECT_EQ(s.tunables.safety.overrun_streak, 7);
  EXPECT_EQ(reply["result"]["applied_at_cycle"], s.tunables_cycle);
  EXPECT_NEAR(cycle_->limiter(0).max_velocity(0), 20.0 * M_PI / 180.0, 1e-12);

  // Again: nothing left to change, and the restart key still says so (it was not applied).
  const nlohmann::json again = reloader.Reload(5, 5000ms);
  ASSERT_EQ(again["ok"], true) << again.dump();
  EXPECT_TRUE(again["result"]["changed"].empty()) << again.dump();
  EXPECT_TRUE(Contains(again["result"]["needs_restart"], "loop.period_s changed: needs a restart"));
}

TEST_F(ReloadTest, TheControllersGainsAlphaScheduleAndVisionThresholdsAreTunables) {
  const std::string markers =
      "    - {color: palm}\n    - {color: back}\n    - {color: fingertips}\n"
      "    - {color: thumb_side}\n    - {color: little_side}\n";
  Write(
      Config("controller:\n  servo: {gain_end_per_s: 4.0}\n"
             "vision:\n  objects:\n    - {color: ball, min_area_px: 20}\n" +
             markers));
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  // The file after the first: every tunable kind changed, and two keys that need a restart.
  const auto write_retuned = [&](const std::string& gain_end_per_s) {
    Write(
        Config("controller:\n"
               "  servo: {gain_start_per_s: 0.5, gain_end_per_s: " +
               gain_end_per_s +
               ", gain_ramp_s: 1.0}\n"
               "  gaze: {gain_per_s: 3.0}\n"
               "  max_fit_rms_px: 1.0\n"
               "  fixed_wrist_yaw_deg: 3.0\n"
               "vision:\n  objects:\n    - {color: ball, min_area_px: 40}\n" +
               markers + "  window_half_size_px: 30\n  grab_timeout_s: 0.5\n"));
  };
  write_retuned("6.0");
  const ReloadPlan plan = PlanReload(file_, running);
  for (const char* change :
       {"controller.servo.gain_start_per_s: 1 -> 0.5", "controller.servo.gain_end_per_s: 4 -> 6",
        "controller.servo.gain_ramp_s: 0.5 -> 1", "controller.gaze.gain_per_s: 4 -> 3",
        "controller.max_fit_rms_px: 1.5 -> 1", "vision.objects[0].min_area_px: 20 -> 40",
        "vision.window_half_size_px: 40 -> 30"}) {
    EXPECT_NE(std::find(plan.changed.begin(), plan.changed.end(), change), plan.changed.end())
        << change << " in " << ::testing::PrintToString(plan.changed);
  }
  EXPECT_EQ(plan.changed.size(), 7u) << ::testing::PrintToString(plan.changed);
  for (const char* restart : {"controller.fixed_wrist_yaw_deg changed: needs a restart",
                              "vision.grab_timeout_s changed: needs a restart"}) {
    EXPECT_NE(std::find(plan.needs_restart.begin(), plan.needs_restart.end(), restart),
              plan.needs_restart.end())
        << restart << " in " << ::testing::PrintToString(plan.needs_restart);
  }
  EXPECT_TRUE(plan.vision_changed);
  EXPECT_EQ(plan.next.controller.servo.gain_end_per_s, 6.0);
  EXPECT_EQ(plan.next.controller.fixed_wrist_yaw_deg, running.controller.fixed_wrist_yaw_deg);
  EXPECT_EQ(plan.next.vision.objects.at(0).min_area_px, 40);
  EXPECT_EQ(plan.next.vision.grab_timeout_s, running.vision.grab_timeout_s);

  // Through the running loop: the status shows the controller's new schedule.
  StartLoop(running);
  Reloader reloader(file_, running, cycle_.get());
  const nlohmann::json reply = reloader.Reload(6, 5000ms);
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  // No activities here: the vision settings have no thread to go to and wait for a restart.
  EXPECT_TRUE(Contains(reply["result"]["needs_restart"],
                       "vision.objects[0].min_area_px changed: needs a restart (no vision runs)"))
      << reply.dump();
  EXPECT_FALSE(Contains(reply["result"]["changed"], "vision.objects[0].min_area_px: 20 -> 40"))
      << reply.dump();
  EXPECT_EQ(reply["result"]["changed"].size(), 5u) << reply.dump();
  const DaemonStatus s = cycle_->status();
  EXPECT_EQ(s.tunables.controller.servo.gain_start_per_s, 0.5);
  EXPECT_EQ(s.tunables.controller.servo.gain_end_per_s, 6.0);
  EXPECT_EQ(s.tunables.controller.servo.gain_ramp_s, 1.0);
  EXPECT_EQ(s.tunables.controller.gaze.gain_per_s, 3.0);

  // Only the servo's gains change now: nothing else is reported.
  write_retuned("5.0");
  const nlohmann::json again = reloader.Reload(7, 5000ms);
  ASSERT_EQ(again["ok"], true) << again.dump();
  EXPECT_EQ(again["result"]["changed"],
            nlohmann::json::array({"controller.servo.gain_end_per_s: 6 -> 5"}))
      << again.dump();
  EXPECT_EQ(cycle_->status().tunables.controller.servo.gain_end_per_s, 5.0);
}

// The leaves of a YAML document by dotted key, as a reload compares them.
void Leaves(YAML::Node node, const std::string& key, std::map<std::string, YAML::Node>* out) {
  if (node.IsMap() && node.size() > 0) {
    for (auto entry : node) {
      const std::string name = entry.first.as<std::string>();
      Leaves(entry.second, key.empty() ? name : key + "." + name, out);
    }
  } else if (node.IsSequence() && node.size() > 0) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      Leaves(node[i], key + "[" + std::to_string(i) + "]", out);
    }
  } else if (node.IsScalar()) {
    out->emplace(key, node);
  }
}

std::map<std::string, std::string> FlatValues(const app::DaemonConfig& config) {
  std::map<std::string, YAML::Node> leaves;
  Leaves(YAML::Load(app::EffectiveConfig(config)), "", &leaves);
  std::map<std::string, std::string> values;
  for (const auto& [key, node] : leaves) values[key] = node.Scalar();
  return values;
}

// Other values for a scalar `text` to try, most likely accepted first.
std::vector<std::string> OtherValues(const std::string& text) {
  if (text == "true") return {"false"};
  if (text == "false") return {"true"};
  std::vector<std::string> values;
  char* end = nullptr;
  const double x = std::strtod(text.c_str(), &end);
  if (!text.empty() && *end == '\0' && std::isfinite(x)) {
    const bool integral = text.find_first_of(".eE") == std::string::npos;
    for (double v : {x + 1.0, x - 1.0, x * 0.9, x * 1.1, 1.0, 2.0, 0.5}) {
      if (v == x || (integral && v != std::floor(v))) continue;
      std::ostringstream out;
      out << (integral ? static_cast<long long>(v) : v);
      if (out.str() != text) values.push_back(out.str());
    }
    return values;
  }
  return {text + "x", "x"};
}

// Walks every key of the daemon's effective config: a key the schema marks tunable (itself
// or a section above it, config::Tunable) is reported changed, not as needing a restart, and
// copied into the next config; every other key needs a restart and keeps its running value.
// One change at a time, so that each key is judged alone.
TEST_F(ReloadTest, EveryKeyTheSchemaMarksTunableIsAppliedAndEveryOtherNeedsARestart) {
  const std::string markers =
      "    - {color: palm}\n    - {color: back}\n    - {color: fingertips}\n"
      "    - {color: thumb_side}\n    - {color: little_side}\n";
  Write(Config("vision:\n  objects:\n    - {color: ball}\n" + markers));
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  const std::map<std::string, std::string> before = FlatValues(running);
  const YAML::Node effective = YAML::Load(app::EffectiveConfig(running));
  int tunable = 0;
  int restart = 0;
  std::vector<std::string> untried;
  for (const auto& [key, old_value] : before) {
    bool tried = false;
    std::vector<std::string> candidates = OtherValues(old_value);
    for (std::size_t c = 0; c < candidates.size() && !tried; ++c) {
      YAML::Node root = YAML::Clone(effective);
      std::map<std::string, YAML::Node> leaves;
      Leaves(root, "", &leaves);
      leaves.at(key) = candidates[c];
      YAML::Emitter out;
      out << root;
      Write(out.c_str());
      std::optional<ReloadPlan> plan;
      try {
        plan = PlanReload(file_, running);
      } catch (const config::ConfigError& e) {
        // Not a value this key takes (out of range, not a name, not a backend): an enum's
        // names come with the refusal.
        const std::string message = e.message();
        const std::size_t names = message.find("one of: ");
        if (c == candidates.size() - 1 && names != std::string::npos && e.key() == key &&
            candidates.size() < 16) {
          std::istringstream list(message.substr(names + 8, message.find(", got") - names - 8));
          for (std::string name; std::getline(list >> std::ws, name, ',');) {
            if (name != old_value) candidates.push_back(name);
          }
        }
        continue;
      }
      tried = true;
      const std::string changed = key + ": " + old_value + " -> ";
      const auto report =
          std::find_if(plan->changed.begin(), plan->changed.end(),
                       [&](const std::string& s) { return s.starts_with(changed); });
      const bool reported = report != plan->changed.end();
      const bool needs_restart =
          std::find(plan->needs_restart.begin(), plan->needs_restart.end(),
                    key + " changed: needs a restart") != plan->needs_restart.end();
      const std::map<std::string, std::string> next = FlatValues(plan->next);
      if (config::IsTunableKey<app::DaemonConfig>(key)) {
        ++tunable;
        EXPECT_TRUE(reported) << key << " in " << ::testing::PrintToString(plan->changed);
        EXPECT_FALSE(needs_restart) << key;
        EXPECT_NE(next.at(key), old_value) << key << " was not copied into the next config";
        if (reported) {
          EXPECT_EQ(changed + next.at(key), *report) << key;
        }
      } else {
        ++restart;
        EXPECT_FALSE(reported) << key << " in " << ::testing::PrintToString(plan->changed);
        EXPECT_TRUE(needs_restart)
            << key << " in " << ::testing::PrintToString(plan->needs_restart);
        EXPECT_EQ(next.count(key) != 0 ? next.at(key) : "(none)", old_value)
            << key << " was applied; it needs a restart";
      }
    }
    if (!tried) untried.push_back(key);
  }
  // Every section of both kinds was walked (the marks' own test is in tests/core).
  for (const char* key :
       {"safety.overrun_streak", "limits.max_velocity_deg_s", "controller.servo.gain_end_per_s",
        "controller.retarget_m", "vision.objects[0].min_area_px", "loop.period_s",
        "vision.grab_timeout_s", "controller.fixed_wrist_yaw_deg"}) {
    EXPECT_EQ(std::find(untried.begin(), untried.end(), key), untried.end()) << key;
  }
  EXPECT_GT(tunable, 0);
  EXPECT_GT(restart, 0);
  EXPECT_LT(untried.size(), before.size() / 4) << ::testing::PrintToString(untried);
}

// The drift: a reload of `limits` reached the daemon's limiters but not the
// controller's. Now each group has one limiter, the daemon cycle's, which the controller's
// commands go through too (DaemonActivities.TheControllersCommandsGoThroughTheCyclesOneLimiter-
// PerGroup): it clamps to the reloaded limits from the cycle that takes them.
TEST_F(ReloadTest, AReloadOfALimitChangesWhatEveryLimiterClampsTo) {
  const std::string robot =
      "loop:\n  period_s: 0.001\nrealtime:\n  priority: 0\n"
      "robot:\n  backend: fake\n  options:\n    groups:\n"
      "      right_arm: {num_joints: 7, min_position: -0.5, max_position: 0.5}\n"
      "      head: {num_joints: 6, min_position: -0.5, max_position: 0.5}\n"
      "control:\n  socket: /tmp/cubreach-reload-test.sock\n";
  Write(robot);
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  robot_ = std::make_unique<hal::fake::FakeRobot>(hal::fake::FakeRobotOptions{
      {{"right_arm", {7, -0.5, 0.5, 1.0, 0.02}}, {"head", {6, -0.5, 0.5, 1.0, 0.02}}}, false});
  Activities activities(running, robot_.get(), nullptr, nullptr);
  std::vector<hal::JointGroup*> groups{robot_->joint_group("right_arm"),
                                       robot_->joint_group("head")};
  cycle_ = std::make_unique<DaemonCycle>(groups, TunablesOf(running), nullptr);
  cycle_->AttachActivities(&activities);
  // Before: 0.5 of the joints' 1 rad/s, 3 deg inside their limits.
  ASSERT_NEAR(cycle_->limiter(0).max_velocity(0), 0.5, 1e-12);
  loop_ = std::make_unique<rt::Loop>(rt::LoopConfig{0.001, rt::OverrunPolicy::kSkipMissed});
  thread_ = std::thread([this] {
    loop_->Run([this](const rt::CycleInfo& info) {
      rt::CycleInfo on_time = info;
      on_time.missed_periods = 0;
      cycle_->Run(on_time);
    });
  });
  constexpr double kDeg = M_PI / 180.0;

  Reloader reloader(file_, running, cycle_.get(), &activities);
  Write(robot + "limits:\n  max_velocity_deg_s: 20\n  position_margin_deg: 7\n");
  const nlohmann::json reply = reloader.Reload(3, 5000ms);
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  StopLoop();  // the limiters are the loop's: read them once it stopped

  const auto expect_clamps_to_new_limits = [&](const control::SetpointLimiter& limiter, int joints,
                                               const std::string& which) {
    for (int j = 0; j < joints; ++j) {
      EXPECT_NEAR(limiter.max_velocity(j), 20.0 * kDeg, 1e-12) << which << " joint " << j;
      EXPECT_NEAR(limiter.max_position(j), 0.5 - 7.0 * kDeg, 1e-12) << which << " joint " << j;
      EXPECT_NEAR(limiter.min_position(j), -0.5 + 7.0 * kDeg, 1e-12) << which << " joint " << j;
    }
  };
  expect_clamps_to_new_limits(cycle_->limiter(0), 7, "the daemon's right_arm limiter");
  expect_clamps_to_new_limits(cycle_->limiter(1), 6, "the daemon's head limiter");
  cycle_.reset();  // before the activities it points to
}

TEST_F(ReloadTest, ABrokenFileKeepsTheRunningConfigAndSaysFileLineAndKey) {
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  StartLoop(running);
  Reloader reloader(file_, running, cycle_.get());
  const std::string common = Config("");
  const int lines = static_cast<int>(std::count(common.begin(), common.end(), '\n'));

  struct Case {
    std::string extra;
    int line;  // where the error is, counted from the first line after the common part
    std::string key;
  };
  const std::vector<Case> cases{
      {"safety:\n  overrun_streak: 0\n", 2, "safety.overrun_streak"},
      {"safety:\n  overrun_streek: 7\n", 2, "safety.overrun_streek"},
      {"safety:\n  safe_state: float\n", 2, "safety.safe_state"},
      // Valid for the schema, but leaves the fake's 57 deg joints no room.
      {"limits:\n  position_margin_deg: 29\n", 2, "limits.position_margin_deg"},
  };
  for (const Case& c : cases) {
    Write(Config(c.extra));
    const nlohmann::json reply = reloader.Reload(6, 5000ms);
    ASSERT_EQ(reply["ok"], false) << c.extra << reply.dump();
    const std::string error = reply["error"];
    const std::string where = file_.string() + ":" + std::to_string(lines + c.line) + ":";
    EXPECT_NE(error.find(where), std::string::npos) << where << " in " << error;
    EXPECT_NE(error.find(c.key), std::string::npos) << error;
    EXPECT_NE(error.find("the running config is kept"), std::string::npos) << error;
    EXPECT_EQ(reply["file"], file_.string());
    EXPECT_EQ(reply["line"], lines + c.line);
    EXPECT_EQ(reply["key"], c.key);
  }
  // A YAML syntax error is located too.
  Write(Config("safety:\n  overrun_streak: [5\n"));
  const nlohmann::json syntax = reloader.Reload(7, 5000ms);
  ASSERT_EQ(syntax["ok"], false);
  EXPECT_NE(syntax["error"].get<std::string>().find(file_.string() + ":"), std::string::npos);
  EXPECT_GT(syntax["line"].get<int>(), 0);

  const DaemonStatus s = cycle_->status();
  EXPECT_EQ(s.tunables_generation, 0u) << "nothing was handed over";
  EXPECT_EQ(s.tunables.safety.overrun_streak, 5);
  EXPECT_EQ(cycle_->monitor().config().overrun_streak, 5);

  // The running config is the one a later good reload is compared with.
  Write(Config("safety:\n  overrun_streak: 6\n"));
  const nlohmann::json fixed = reloader.Reload(8, 5000ms);
  ASSERT_EQ(fixed["ok"], true) << fixed.dump();
  EXPECT_TRUE(Contains(fixed["result"]["changed"], "safety.overrun_streak: 5 -> 6"));
  EXPECT_TRUE(fixed["result"]["needs_restart"].empty()) << fixed.dump();
}

// Each reload planned from the running config of the last one, as the Reloader does (issue
// 16: 500 reloads in a row took longer each batch and the daemon's memory grew). The running
// config's backend options are YAML nodes; dumping them into the effective config once merged
// the dump's nodes into their document, so every reload's dump stayed held by the running
// config and the next reload copied them all again. A reload allocates as much as the first.
TEST_F(ReloadTest, AReloadHoldsNothingOfTheReloadsBeforeIt) {
  app::DaemonConfig running = app::LoadDaemonConfig(file_);
  auto allocations_of_one_reload = [&] {
    test_support::ResetCountedAllocations();
    test_support::CountAllocations(true);
    ReloadPlan plan = PlanReload(file_, running);
    running = std::move(plan.next);
    test_support::CountAllocations(false);
    return test_support::CountedAllocations();
  };
  for (int i = 0; i < 5; ++i) (void)allocations_of_one_reload();
  const long early = allocations_of_one_reload();
  for (int i = 0; i < 200; ++i) (void)allocations_of_one_reload();
  const long late = allocations_of_one_reload();
  EXPECT_GT(early, 0);
  EXPECT_LE(late, early) << "the 206th reload allocated " << late << " times, the 6th " << early;
  // And what the running config holds is the file's options, not the dumps.
  EXPECT_EQ(app::EffectiveConfig(running), app::EffectiveConfig(app::LoadDaemonConfig(file_)));
}

TEST_F(ReloadTest, AReloadTheLoopDoesNotTakeIsAnErrorNotASilentSuccess) {
  const app::DaemonConfig running = app::LoadDaemonConfig(file_);
  robot_ = std::make_unique<hal::fake::FakeRobot>(hal::fake::FakeRobotOptions{});
  std::vector<hal::JointGroup*> groups{robot_->joint_group("right_arm")};
  DaemonCycle cycle(groups, TunablesOf(running), nullptr);  // no loop runs it
  Reloader reloader(file_, running, &cycle);
  Write(Config("safety:\n  overrun_streak: 7\n"));
  const nlohmann::json reply = reloader.Reload(9, 50ms);
  EXPECT_EQ(reply["ok"], false) << reply.dump();
  EXPECT_NE(reply["error"].get<std::string>().find("has not taken"), std::string::npos);
}

}  // namespace
}  // namespace cubreach::daemon
