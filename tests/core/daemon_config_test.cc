#include "apps/common/daemon_config.h"
#include "tests/support/build_paths.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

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
  EXPECT_NE(effective.find("time_constant_s"), std::string::npos)
      << "defaults of the backend shown";
}

TEST(DaemonConfig, UnknownBackendIsLocated) {
  RegisterBackends();
  const auto path = WriteTemp("cubreach-unknown-backend.yaml",
                              "loop: {period_s: 0.002}\nrobot:\n  backend: sims\n");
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

// Issue 16: `cameras.options: {foo: 1}` was accepted with the robot's own cameras, although
// every camera backend refuses a key it does not know.
TEST(DaemonConfig, TheRobotsCamerasRefuseAnyOptionNamingTheKey) {
  RegisterBackends();
  const auto path = WriteTemp("cubreach-robot-camera-options.yaml",
                              "robot:\n  backend: fake\ncameras:\n  backend: robot\n"
                              "  options:\n    foo: 1\n");
  try {
    (void)LoadDaemonConfig(path);
    FAIL() << "an option of the robot's cameras was accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path.string());
    EXPECT_EQ(e.line(), 6);
    EXPECT_EQ(e.key(), "cameras.options.foo");
    EXPECT_NE(e.message().find("unknown key 'foo'"), std::string::npos) << e.what();
  }
  // None, or an empty mapping, is what they take.
  const auto none = WriteTemp("cubreach-robot-camera-no-options.yaml",
                              "robot:\n  backend: fake\ncameras:\n  backend: robot\n"
                              "  options: {}\n");
  EXPECT_EQ(LoadDaemonConfig(none).cameras.backend, "robot");
}

// The documentation of `robot.options` points to `config defaults --backend NAME`: that names
// every backend's options, whichever registry holds it.
TEST(DaemonConfig, EveryBackendsOptionsAreDocumentedByName) {
  EXPECT_NE(config::DocumentDefaults<DaemonConfig>().find("config defaults --backend NAME"),
            std::string::npos);
  const std::string sim = DocumentBackendOptions("sim");
  EXPECT_NE(sim.find("# robot backend 'sim'"), std::string::npos) << sim;
  EXPECT_NE(sim.find("scenario:"), std::string::npos) << sim;
  EXPECT_NE(DocumentBackendOptions("fake").find("groups:"), std::string::npos);
  EXPECT_NE(DocumentBackendOptions("can").find("buses:"), std::string::npos);
  EXPECT_NE(DocumentBackendOptions("replay").find("log:"), std::string::npos);
  const std::string shm = DocumentBackendOptions("shm");
  EXPECT_NE(shm.find("# cameras backend 'shm'"), std::string::npos) << shm;
  EXPECT_NE(DocumentBackendOptions("robot").find("no options"), std::string::npos);
  try {
    (void)DocumentBackendOptions("nosuch");
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("unknown backend 'nosuch'; known: "), std::string::npos) << message;
    EXPECT_NE(message.find("shm"), std::string::npos) << message;
    EXPECT_NE(message.find("sim"), std::string::npos) << message;
  }
}

// Issue 16: cpu_affinity is bounded by what it can mean, a CPU set's CPU_SETSIZE CPUs.
TEST(DaemonConfig, ACpuListLongerThanACpuSetIsRefusedAtItsKey) {
  std::string cpus = "[0";
  for (int i = 1; i < 1025; ++i) cpus += ",0";
  try {
    (void)config::LoadString<DaemonConfig>("realtime:\n  cpu_affinity: " + cpus + "]\n",
                                           "cpus.yaml");
    FAIL() << "1025 CPUs were accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key(), "realtime.cpu_affinity");
    EXPECT_NE(e.message().find("at most 1024 CPUs (CPU_SETSIZE), got a list of 1025"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(config::LoadString<DaemonConfig>("realtime:\n  cpu_affinity: [0, 1]\n", "ok.yaml")
                .realtime.cpu_affinity.size(),
            2u);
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
                "control: {socket: /tmp/c.sock, group: root, max_clients: 2}\n"
                "safety: {max_vision_age_s: 0.25, overrun_streak: 9, safe_state: idle}\n");
  const DaemonConfig c = LoadDaemonConfig(path);
  EXPECT_EQ(c.control.socket, "/tmp/c.sock");
  EXPECT_EQ(c.control.group, "root");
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

// What cubreachd refuses at its start, `config check` refuses too, located at the key: a
// config that passes the check starts the daemon.
TEST(DaemonConfig, WhatTheDaemonWouldRefuseConfigCheckRefusesAtTheKey) {
  RegisterBackends();
  struct Case {
    std::string yaml;
    std::string key;
    std::string says;
  };
  const std::vector<Case> cases = {
      {"controller:\n  arm_side: left\n", "controller.arm_side", "right arm only"},
      {"controller:\n  fixed_head_deg: [-320, 0, 0, 0, 0, 0]\n", "controller.fixed_head_deg[0]",
       "-320 deg is outside the range of"},
      {"controller:\n  torso_deg: [0, 500, 0]\n", "controller.torso_deg[1]",
       "500 deg is outside the range of"},
      {"controller:\n  arm_box_min_deg: [-500, 0, 0, 0, 0, 0]\n  arm_box_max_deg: [0, 10, 10, "
       "10, 10, 10]\n",
       "controller.arm_box_min_deg[0]", "-500 deg is outside the range of"},
      {"controller:\n  arm_box_min_deg: [-30, 0]\n  arm_box_max_deg: [-10, 10]\n",
       "controller.arm_box_min_deg", "has 2 values"},
      {"controller:\n  arm_box_min_deg: [-10, 20, 20, 20, 0, 0]\n  arm_box_max_deg: [-30, 30, "
       "30, 30, 10, 10]\n",
       "controller.arm_box_max_deg[0]", "the box is empty"},
      {"controller:\n  hand_markers_m: [[0, 0, 0], [0, 0, 0.01], [0, 0.01, 0], [0.01, 0, 0]]\n",
       "controller.hand_markers_m", "has 4 positions"},
      {"control:\n  socket: /tmp/" + std::string(120, 's') + ".sock\n", "control.socket",
       "a Unix socket's path holds at most 107"},
      {"control:\n  group: no-such-group-here\n", "control.group", "no group 'no-such-group-here'"},
      // A marker's colour names its DDS topic cubreach/markers/<colour>.
      {"vision:\n  colors: colors.yaml\n  objects:\n    - {color: ball}\n    - {color: palm}\n"
       "    - {color: back}\n    - {color: finger-tips}\n    - {color: thumb}\n"
       "    - {color: little}\ndds:\n  enabled: true\n",
       "vision.objects[3].color", "names the marker's topic cubreach/markers/finger-tips"},
  };
  for (const Case& c : cases) {
    const auto path =
        WriteTemp("cubreach-daemon-refused.yaml", "robot: {backend: fake}\n" + c.yaml);
    try {
      (void)LoadDaemonConfig(path);
      ADD_FAILURE() << "accepted:\n" << c.yaml;
    } catch (const config::ConfigError& e) {
      EXPECT_EQ(e.key(), c.key) << e.what();
      EXPECT_GE(e.line(), 2) << e.what();
      EXPECT_NE(e.message().find(c.says), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace cubreach::app
