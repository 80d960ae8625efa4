// Bus configuration: unit conversions with the reference's worked values, schema errors
// located in the file, the start-up bus-load check, and the example configs in config/can/.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include <fmt/format.h>

#include "core/config_schema.h"
#include "drivers/icub_can/bus_config.h"
#include "drivers/icub_can/bus_load.h"
#include "drivers/icub_can/can_backend.h"
#include "hal/backend_registry.h"
#include "tests/support/build_paths.h"

namespace cubreach::icub_can {
namespace {

// The `robot:` section of a daemon config, checked by its backend as `cubreach config check`
// does (without linking the applications).
hal::BackendSelection CheckRobotSection(const std::filesystem::path& file) {
  const YAML::Node root = config::ParseYamlFile(file);
  config::Section robot;
  robot.node = root["robot"];
  robot.file = file.string();
  robot.key = "robot";
  hal::BackendSelection selection = config::LoadSection<hal::BackendSelection>(robot);
  hal::Robots().Check(selection);
  return selection;
}

JointConfig Joint(double encoder, double zero_deg, double min_deg = -90, double max_deg = 90) {
  JointConfig j;
  j.name = "j";
  j.encoder = encoder;
  j.zero_deg = zero_deg;
  j.min_deg = min_deg;
  j.max_deg = max_deg;
  return j;
}

TEST(Units, ReferenceWorkedValues) {
  // icub_left_arm_safe.ini: joint 0 Encoder -11.38 Zeros -180 -> 2048.4 ticks at 0 deg;
  // joint 4 Encoder -706.67 Zeros 90 -> -63600.3 ticks.
  EXPECT_EQ(RadiansToTicks(0.0, Joint(-11.38, -180)), 2048);
  EXPECT_EQ(RadiansToTicks(0.0, Joint(-706.67, 90)), -63600);
  // ticks -> deg = ticks / Encoder - Zeros
  EXPECT_NEAR(TicksToRadians(2048.4, Joint(-11.38, -180)), 0.0, 1e-12);
  EXPECT_NEAR(TicksToRadians(0, Joint(-11.38, -180)) * kDegPerRad, 180.0, 1e-9);
  // Velocities carry no offset.
  EXPECT_NEAR(RadPerSecondToTicksPerSecond(kRadPerDeg, Joint(-11.38, -180)), -11.38, 1e-12);
  EXPECT_NEAR(TicksPerSecondToRadPerSecond(-11.38, Joint(-11.38, -180)), kRadPerDeg, 1e-12);
}

TEST(Units, RoundTripWithinHalfATick) {
  const JointConfig j = Joint(-978.46, -52, -20, 40);
  for (double deg = -20; deg <= 40; deg += 0.37) {
    const double rad = deg * kRadPerDeg;
    const std::int32_t t = RadiansToTicks(rad, j);
    EXPECT_LE(std::abs(TicksToRadians(t, j) - rad), 0.5 / 978.46 * kRadPerDeg + 1e-15) << deg;
  }
}

TEST(Units, SaturateAndOrderLimits) {
  EXPECT_EQ(RadiansToTicks(1e12, Joint(11.375, 0)), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(RadiansToTicks(std::nan(""), Joint(11.375, 0)), std::numeric_limits<std::int32_t>::min());
  // A negative encoder factor makes the max angle the smaller tick count: limits come ordered.
  const auto [lo, hi] = LimitTicks(Joint(-11.38, -180, -95.5, 10));
  EXPECT_LT(lo, hi);
  EXPECT_EQ(lo, RadiansToTicks(10 * kRadPerDeg, Joint(-11.38, -180)));
  EXPECT_EQ(hi, RadiansToTicks(-95.5 * kRadPerDeg, Joint(-11.38, -180)));
}

constexpr const char* kBus = R"(
interface: vcan0
groups:
  right_arm:
    joints:
      - {name: a0, board: 1, axis: 0, encoder: -11.38, zero_deg: -180}
      - {name: a1, board: 1, axis: 1, encoder: -11.38, zero_deg: -315}
      - {name: a2, board: 2, axis: 0, encoder: -11.38, zero_deg: 24.26}
      - {name: a3, board: 2, axis: 1, encoder: -11.38, zero_deg: -180}
      - {name: a4, board: 3, axis: 0, encoder: -706.67, zero_deg: 90}
      - {name: a5, board: 3, axis: 1, encoder: -978.46, zero_deg: -20}
      - {name: a6, board: 4, axis: 0, encoder: -978.46, zero_deg: -52}
)";

TEST(BusConfigSchema, LoadsAndLocatesErrors) {
  const BusConfig bus = config::LoadString<BusConfig>(kBus, "bus.yaml");
  ASSERT_EQ(bus.groups.at("right_arm").joints.size(), 7u);
  EXPECT_EQ(UsedAddresses(bus), (std::vector<int>{1, 2, 3, 4}));
  EXPECT_DOUBLE_EQ(BroadcastPeriod(bus, 1), 0.005);
  EXPECT_EQ(bus.broadcast.Mask(), 0x001u | 0x004u | 0x010u);

  std::string twice = kBus;
  twice += "      - {name: a7, board: 4, axis: 0, encoder: 2.83}\n";
  try {
    config::LoadString<BusConfig>(twice, "bus.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "groups");
    EXPECT_NE(e.message().find("board 4 axis 0 is already used"), std::string::npos) << e.what();
  }
  std::string bad_axis = kBus;
  bad_axis += "      - {name: a7, board: 4, axis: 2, encoder: 2.83}\n";
  try {
    config::LoadString<BusConfig>(bad_axis, "bus.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "groups.right_arm.joints[7].axis");
    EXPECT_EQ(e.line(), 13);  // the raw string starts with a newline
    EXPECT_NE(e.message().find("[0, 1]"), std::string::npos) << e.what();
  }
  std::string zero = kBus;
  zero += "      - {name: a7, board: 4, axis: 1, encoder: 0}\n";
  EXPECT_THROW(config::LoadString<BusConfig>(zero, "bus.yaml"), config::ConfigError);
  std::string no_position = kBus;
  no_position += "broadcast: {position: false}\n";
  EXPECT_THROW(config::LoadString<BusConfig>(no_position, "bus.yaml"), config::ConfigError);
}

// `n` joints on distinct (board, axis) pairs, as long as there are enough of them.
std::string Joints(int n, const std::string& prefix = "j") {
  std::string out;
  for (int i = 0; i < n; ++i) {
    out += fmt::format("      - {{name: {}{}, board: {}, axis: {}, encoder: 11.375}}\n", prefix, i,
                       1 + (i / 2) % 14, i % 2);
  }
  return out;
}

// Loads `yaml` and returns the error's key and message, or "" when it loads.
template <typename T>
std::pair<std::string, std::string> LoadError(const std::string& yaml) {
  try {
    config::LoadString<T>(yaml, "bus.yaml");
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "bus.yaml");
    EXPECT_GT(e.line(), 0);
    return {e.key(), e.message()};
  }
  return {};
}

TEST(BusConfigSchema, ListsAreBoundedByTheProtocol) {
  // Joints of a group: 14 addresses × 2 axes.
  const auto group = [](int n) { return "groups:\n  arm:\n    joints:\n" + Joints(n); };
  EXPECT_EQ(LoadError<BusConfig>(group(28)).first, "");
  auto [key, message] = LoadError<BusConfig>(group(29));
  EXPECT_EQ(key, "groups.arm.joints");
  EXPECT_NE(message.find("at most 28 entries (14 CAN addresses, 2 axes each), got 29"),
            std::string::npos)
      << message;

  // Groups of a bus: each has a joint of its own.
  const auto groups = [](int n) {
    std::string yaml = "groups:\n";
    for (int g = 0; g < n; ++g) {
      yaml += fmt::format("  g{}:\n    joints:\n", g) +
              fmt::format("      - {{name: j{}, board: {}, axis: {}, encoder: 11.375}}\n", g,
                          1 + (g / 2) % 14, g % 2);
    }
    return yaml;
  };
  EXPECT_EQ(LoadError<BusConfig>(groups(28)).first, "");
  std::tie(key, message) = LoadError<BusConfig>(groups(29));
  EXPECT_EQ(key, "groups");
  EXPECT_NE(message.find("at most 28 entries"), std::string::npos) << message;

  // Boards: addresses 1..14.
  const auto boards = [&](int n) {
    std::string yaml = group(1) + "boards:\n";
    for (int b = 0; b < n; ++b) yaml += fmt::format("  - {{address: {}, type: bll}}\n", 1 + b % 14);
    return yaml;
  };
  EXPECT_EQ(LoadError<BusConfig>(boards(14)).first, "");
  std::tie(key, message) = LoadError<BusConfig>(boards(15));
  EXPECT_EQ(key, "boards");
  EXPECT_NE(message.find("at most 14 entries (CAN addresses 1..14), got 15"), std::string::npos)
      << message;

  // Buses of the backend and of a replay.
  const auto buses = [](int n) {
    std::string yaml = "buses:\n";
    for (int b = 0; b < n; ++b) {
      yaml += fmt::format(
          "  - interface: vcan{}\n    groups:\n      g{}:\n        joints:\n"
          "          - {{name: j{}, board: 1, axis: 0, encoder: 11.375}}\n",
          b, b, b);
    }
    return yaml;
  };
  EXPECT_EQ(LoadError<CanBackendOptions>(buses(16)).first, "");
  std::tie(key, message) = LoadError<CanBackendOptions>(buses(17));
  EXPECT_EQ(key, "buses");
  EXPECT_NE(message.find("at most 16 entries (buses of one robot), got 17"), std::string::npos)
      << message;
  EXPECT_EQ(LoadError<ReplayBackendOptions>("log: x.log\n" + buses(16)).first, "");
  std::tie(key, message) = LoadError<ReplayBackendOptions>("log: x.log\n" + buses(17));
  EXPECT_EQ(key, "buses");
  EXPECT_NE(message.find("at most 16 entries"), std::string::npos) << message;
}

TEST(BusLoadCheck, ArmAtTwoHundredHertzFitsWithTheFigures) {
  const BusConfig bus = config::LoadString<BusConfig>(kBus, "bus.yaml");
  const BusLoad load = EstimateBusLoad(bus);
  EXPECT_EQ(load.joints, 7);
  EXPECT_EQ(load.boards, 4);
  EXPECT_NEAR(load.command_frames_per_s, 1400.0, 1e-9);
  EXPECT_NEAR(load.broadcast_frames_per_s, 800.0, 1e-9);   // POSITION from 4 boards every 5 ms
  EXPECT_NEAR(load.status_frames_per_s, 4 * 1.2, 1e-9);    // forced every 5 s + 1 change/s
  EXPECT_NEAR(load.capacity_frames_per_s, 1e6 / 135, 1e-9);
  EXPECT_NEAR(load.share, 2204.8 / (1e6 / 135), 1e-9);
  EXPECT_NO_THROW(CheckBusLoad(bus));
  EXPECT_NE(load.Describe().find("29.8 %"), std::string::npos) << load.Describe();
}

TEST(BusLoadCheck, RefusesAboveTheBudgetWithTheFigures) {
  BusConfig bus = config::LoadString<BusConfig>(kBus, "bus.yaml");
  bus.command_period_s = 0.001;  // 7000 + 800 + 4.8 frames/s = 105 % of the bus
  try {
    CheckBusLoad(bus);
    FAIL() << "a 1 kHz command stream of 7 joints cannot fit";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("7804.8 frames/s"), std::string::npos) << what;
    EXPECT_NE(what.find("105.4 %"), std::string::npos) << what;
    EXPECT_NE(what.find("70 % allowed"), std::string::npos) << what;
    EXPECT_NE(what.find("command_period_s ≥ 0.0016"), std::string::npos) << what;
  }
  bus.command_period_s = 0.005;
  bus.max_bus_load = 0.25;  // 29.8 % > 25 %
  EXPECT_THROW(CheckBusLoad(bus), std::invalid_argument);
  bus.max_bus_load = 0.30;
  EXPECT_NO_THROW(CheckBusLoad(bus));
}

TEST(BusLoadCheck, ConfigCheckLocatesTheRefusal) {
  RegisterBackends();
  const std::string text = std::string("robot:\n  backend: can\n  options:\n    buses:\n      - ") +
                           "interface: vcan0\n        command_period_s: 0.001\n        groups:\n"
                           "          right_arm:\n            joints:\n"
                           "              - {name: a0, board: 1, axis: 0, encoder: -11.38}\n"
                           "              - {name: a1, board: 1, axis: 1, encoder: -11.38}\n"
                           "              - {name: a2, board: 2, axis: 0, encoder: -11.38}\n"
                           "              - {name: a3, board: 2, axis: 1, encoder: -11.38}\n"
                           "              - {name: a4, board: 3, axis: 0, encoder: -11.38}\n"
                           "              - {name: a5, board: 3, axis: 1, encoder: -11.38}\n";
  const auto path = std::filesystem::temp_directory_path() / "cubreach_busload.yaml";
  {
    std::ofstream(path) << text;
  }
  try {
    CheckRobotSection(path);
    FAIL() << "6 joints at 1 kHz + 3 boards is 6000+600 frames/s = 89 %";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "robot.options.buses[0].command_period_s");
    EXPECT_EQ(e.line(), 6);
    EXPECT_NE(e.message().find("over its load budget"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

// The example configs load, pass the load check, and use the reference's factors: the robot's
// (icub-*.yaml) the right arm's own (icub_right_arm_safe.ini: +11.38 ticks/deg, zero 180); the
// simulator's vcan configs the ones their virtual boards are loaded with.
TEST(ExampleConfigs, LoadAndFit) {
  RegisterBackends();
  const std::filesystem::path dir = std::filesystem::path(CUBREACH_SOURCE_DIR) / "config" / "can";
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml" || entry.path().filename().string().find("faults") == 0) {
      continue;
    }
    SCOPED_TRACE(entry.path().string());
    const hal::BackendSelection robot = CheckRobotSection(entry.path());
    EXPECT_EQ(robot.backend, "can");
    const auto options = config::LoadSection<CanBackendOptions>(robot.options);
    for (const BusConfig& bus : options.buses) {
      EXPECT_LE(EstimateBusLoad(bus).share, bus.max_bus_load);
      if (bus.groups.count("right_arm") != 0) {
        const JointConfig& shoulder = bus.groups.at("right_arm").joints.at(0);
        const bool robot_config = entry.path().filename().string().rfind("icub-", 0) == 0;
        EXPECT_DOUBLE_EQ(shoulder.encoder, robot_config ? 11.38 : -11.38);
        EXPECT_DOUBLE_EQ(shoulder.zero_deg, robot_config ? 180 : -180);
        EXPECT_EQ(shoulder.board, 1);
      }
      if (bus.groups.count("head") != 0) {
        const JointConfig& neck_pitch = bus.groups.at("head").joints.at(0);
        EXPECT_DOUBLE_EQ(neck_pitch.encoder, -1951.29);
        EXPECT_DOUBLE_EQ(neck_pitch.zero_deg, 40);
      }
    }
    ++checked;
  }
  EXPECT_GE(checked, 2);
}

}  // namespace
}  // namespace cubreach::icub_can
