#include "apps/common/daemon_config.h"
#include "tests/support/build_paths.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace cubreach::app {
namespace {

std::filesystem::path WriteTemp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << text;
  return path;
}

TEST(DaemonConfig, ShippedExampleIsValid) {
  RegisterBackends();
  const DaemonConfig c = LoadDaemonConfig(std::string(CUBREACH_SOURCE_DIR) + "/config/fake.yaml");
  EXPECT_EQ(c.robot.backend, "fake");
  const std::string effective = EffectiveConfig(c);
  EXPECT_NE(effective.find("num_joints: 7"), std::string::npos) << effective;
  EXPECT_NE(effective.find("time_constant_s"), std::string::npos) << "defaults of the backend shown";
}

TEST(DaemonConfig, UnknownBackendIsLocated) {
  RegisterBackends();
  const auto path = WriteTemp("cubreach-unknown-backend.yaml", "loop: {period_s: 0.002}\nrobot:\n  backend: sims\n");
  try {
    (void)LoadDaemonConfig(path);
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path.string());
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.key(), "robot.backend");
    // The message lists every registered backend, whichever modules are built.
    EXPECT_NE(e.message().find("unknown backend 'sims'; known: "), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("fake"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, BackendOptionErrorIsLocatedInsideTheOptions) {
  RegisterBackends();
  const auto path = WriteTemp("cubreach-bad-options.yaml",
                              "robot:\n  backend: fake\n  options:\n    groups:\n      arm: "
                              "{num_joints: 7, min_position: 1, max_position: -1}\n");
  try {
    (void)LoadDaemonConfig(path);
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 5);
    EXPECT_EQ(e.key(), "robot.options.groups.arm.max_position");
    EXPECT_NE(e.message().find("max_position > min_position"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, ControlSocketAndSafetySectionsLoadAndAreChecked) {
  RegisterBackends();
  const DaemonConfig defaults =
      LoadDaemonConfig(std::string(CUBREACH_SOURCE_DIR) + "/config/fake.yaml");
  EXPECT_EQ(defaults.control.socket, "/run/cubreach/cubreachd.sock");
  EXPECT_EQ(defaults.safety.safe_state, control::SafeStateAction::kHold);

  const auto path =
      WriteTemp("cubreach-daemon-safety.yaml",
                "robot: {backend: fake}\n"
                "control: {socket: /tmp/c.sock, group: robot, max_clients: 2}\n"
                "safety: {max_vision_age_s: 0.25, overrun_streak: 9, safe_state: idle}\n");
  const DaemonConfig c = LoadDaemonConfig(path);
  EXPECT_EQ(c.control.socket, "/tmp/c.sock");
  EXPECT_EQ(c.control.group, "robot");
  EXPECT_EQ(c.control.max_clients, 2);
  EXPECT_EQ(c.safety.max_vision_age_s, 0.25);
  EXPECT_EQ(c.safety.overrun_streak, 9);
  EXPECT_EQ(c.safety.safe_state, control::SafeStateAction::kIdle);
  EXPECT_NE(EffectiveConfig(c).find("safe_state: idle"), std::string::npos);

  const auto bad = WriteTemp("cubreach-daemon-bad-safety.yaml",
                             "robot: {backend: fake}\nsafety:\n  safe_state: brake\n");
  try {
    (void)LoadDaemonConfig(bad);
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.key(), "safety.safe_state");
  }
}

}  // namespace
}  // namespace cubreach::app
