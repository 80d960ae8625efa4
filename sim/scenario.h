#pragma once

/// @file
/// A simulator scenario: the physics settings, the robot (initial pose, motors, hand markers),
/// the floor, an optional table, the ball, extra objects, lights and cameras. Loaded from YAML
/// (`config/scenarios/*.yaml`) with `config::Schema`, so that every error names file, line,
/// column and key; `cubreach config defaults` style documentation comes from the same schema.
///
/// Positions are in the world frame (x forward, y left, z up, origin on the floor at the pole;
/// see kinematics/frames.h), in metres. Joint angles in scenario files are in degrees (the keys
/// say `_deg`), in board order.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/config_schema.h"
#include "hal/stereo_camera.h"
#include "kinematics/frames.h"

namespace cubreach::sim {

/// A colour with components in [0, 1]. In YAML: a name (`red`, `green`, `blue`, `yellow`,
/// `cyan`, `magenta`, `orange`, `purple`, `pink`, `brown`, `white`, `grey`, `black`) or a list
/// `[r, g, b]` of numbers in [0, 1].
struct Colour {
  double r{1.0};
  double g{1.0};
  double b{1.0};
  friend bool operator==(const Colour&, const Colour&) = default;
};
/// The named colours, for documentation and tests.
std::vector<std::pair<std::string, Colour>> NamedColours();

struct PhysicsConfig {
  double step_s{0.001};                            ///< ODE step [s]
  std::array<double, 3> gravity{0.0, 0.0, -9.81};  ///< [m/s²]
  double erp{0.2};                                 ///< joint error reduction per step
  double cfm{1e-9};                                ///< joint constraint force mixing
  double contact_friction{0.9};                    ///< Coulomb friction coefficient
  double contact_erp{0.2};
  double contact_cfm{1e-5};
  double contact_bounce{0.1};
  double stop_margin_deg{0.5};      ///< mechanical stops this far inside the published limits
  double max_linear_speed{25.0};    ///< [m/s]; any body faster than this is a blow-up
  double max_angular_speed{400.0};  ///< [rad/s]
};

/// Motor-board settings of one joint group. Empty lists take the group's defaults.
struct MotorConfig {
  std::vector<double> max_velocity_deg_s{};  ///< per joint
  std::vector<double> max_torque_nm{};       ///< per joint
  double reference_velocity_deg_s{40.0};     ///< speed of position-mode moves until set
  double max_acceleration_deg_s2{1500.0};    ///< trajectory generator's acceleration limit
  double position_gain{60.0};                ///< [1/s] velocity per unit position error of the loop
  double idle_friction_nm{0.3};              ///< gearbox friction when idle or disabled [N·m]
  double idle_damping_nms{0.3};              ///< its viscous part [N·m·s/rad]
  double velocity_timeout_s{0.1};  ///< velocity mode stops without a new command; 0 = never
};

struct MarkerConfig {
  std::string name{};
  Colour colour{};
  std::array<double, 3> position{};  ///< in the hand frame [m]
  double radius{0.009};              ///< [m]
};

struct RobotConfig {
  std::array<double, 3> root_position{-0.026, 0.0, 0.5976};  ///< p_WorldRoot [m]
  std::string arm_version{"2.0"};                            ///< iKin arm/torso version
  std::string head_version{"2.0"};                           ///< iKin eye version
  bool left_arm{false};                                      ///< simulate the left arm too
  bool torso_locked{true};  ///< torso joints held at torso_deg, commands refused
  std::array<double, 3> torso_deg{0.0, 0.0, 0.0};  ///< yaw, roll, pitch
  std::array<double, 7> right_arm_deg{-5.0, 85.0, 45.0, 95.0, -25.0, -35.0, 5.0};
  /// Hanging at the side, clear of the default table (the elbow bent forward would meet it).
  std::array<double, 7> left_arm_deg{0.0, 40.0, 0.0, 15.0, 0.0, 0.0, 0.0};
  /// The head pose the demo babbles with: looking down at the table in front of the right hand.
  std::array<double, 6> head_deg{-32.0, 0.0, -16.0, -25.0, 0.0, 11.0};
  /// On the right hand; defaults in the constructor. The left hand carries them mirrored
  /// (kinematics::MirroredHandPoint), in the same colours.
  std::vector<MarkerConfig> markers;
  MotorConfig arm_motors{};
  MotorConfig head_motors{};
  MotorConfig torso_motors{};
  Colour colour{0.86, 0.86, 0.88};  ///< of the covers
  RobotConfig();
};

struct FloorConfig {
  Colour colour_a{0.55, 0.55, 0.55};
  Colour colour_b{0.42, 0.42, 0.42};
  double tile_m{0.5};  ///< checker size; 0 = plain colour_a
};

struct TableConfig {
  bool enabled{true};
  std::array<double, 3> top_centre{0.45, 0.0, 0.55};  ///< centre of the top surface [m]
  std::array<double, 2> top_size{0.6, 1.0};           ///< along x and y [m]
  double thickness{0.03};                             ///< of the top [m]
  double leg_width{0.04};
  Colour colour{0.55, 0.38, 0.22};
};

struct BallConfig {
  bool enabled{true};
  Colour colour{0.9, 0.1, 0.1};
  double radius{0.04};
  std::array<double, 3> position{0.25, -0.10, 0.59};
  double mass{0.05};
  bool fixed{false};  ///< held in place (a static body) instead of free to roll
};

enum class ObjectShape { kSphere, kBox, kCylinder };

struct ObjectConfig {
  std::string name{};
  ObjectShape shape{ObjectShape::kBox};
  /// sphere: [radius]; box: [x, y, z]; cylinder: [radius, length] (axis along z) [m]
  std::vector<double> size{0.05, 0.05, 0.05};
  std::array<double, 3> position{};
  std::array<double, 3> rotation_deg{};  ///< roll, pitch, yaw (x, then y, then z, fixed axes)
  Colour colour{0.2, 0.6, 0.9};
  double mass{0.1};
  bool fixed{false};
};

/// One pose of the calibration board: its centre in the world and its roll, pitch, yaw (x,
/// then y, then z, fixed axes). At zero rotation the printed face looks up (+z); pitch −90°
/// turns it towards the robot (−x).
struct BoardPoseConfig {
  std::array<double, 3> position{0.5, 0.0, 1.0};  ///< [m]
  std::array<double, 3> rotation_deg{0.0, -90.0, 0.0};
};

/// A chessboard for camera calibration (`cubreach camera calibrate`, `cubreach calibrate
/// eye-head`): black and white squares on a white plate, moved through `poses`, each held
/// `hold_s` of simulated time, then from the first again; meanwhile the head may be moved
/// through `head_poses_deg` (the same rhythm; position mode, as a client would). Drawn only: it
/// takes no part in the physics.
///
/// Board frame: origin at the centre of the inner corners, x along the rows of squares
/// (`inner_corners[0]` corners), y along the columns (`inner_corners[1]`), z out of the face.
/// The face (the squares' top) lies at z = 0.
struct CalibrationBoardConfig {
  bool enabled{false};
  std::array<int, 2> inner_corners{9, 6};  ///< corners where four squares meet, along x and y
  double square_m{0.025};                  ///< side of a square [m]
  double margin_m{0.025};                  ///< white border beyond the outer squares [m]
  std::vector<BoardPoseConfig> poses{BoardPoseConfig{}};
  /// Head postures (board order [deg]) taken in turn; empty: the head is left to its clients.
  std::vector<std::array<double, 6>> head_poses_deg{};
  double hold_s{0.5};  ///< simulated time at each pose [s]
};

struct LightConfig {
  std::array<double, 3> direction{0.3, 0.4, 1.0};  ///< towards the light (normalised on use)
  double diffuse{0.6};
  Colour colour{};
};

struct LightingConfig {
  double ambient{0.4};
  std::vector<LightConfig> lights;  ///< defaults: a key light and a fill light
  Colour background{0.78, 0.82, 0.88};
  LightingConfig();
};

struct EyeCameraConfig {
  int width{320};
  int height{240};
  /// Intrinsics; null derives them from the image height and a 50° vertical field of view as
  /// iCub_SIM does (fy = h/2 · cot 25°: 257.34 at 240 rows, 514.68 at 480), cx = w/2, cy = h/2.
  std::optional<double> fx{};
  std::optional<double> fy{};
  std::optional<double> cx{};
  std::optional<double> cy{};
  double rate_hz{30.0};      ///< frames per second of simulated time
  double noise_stddev{0.0};  ///< Gaussian pixel noise [grey levels, 0–255]
  int msaa_samples{4};       ///< anti-aliasing samples (1 = none)
  double near_m{0.02};       ///< clipping planes [m]
  double far_m{20.0};
};

struct WorldCameraConfig {
  std::array<double, 3> position{0.95, -0.8, 1.15};
  std::array<double, 3> look_at{0.15, -0.05, 0.68};
  int width{640};
  int height{480};
  double vertical_fov_deg{45.0};
};

struct Scenario {
  std::string name{"unnamed"};
  std::string description{};
  std::uint64_t seed{1};  ///< seeds the pixel noise; same scenario and seed → same run
  PhysicsConfig physics{};
  RobotConfig robot{};
  FloorConfig floor{};
  TableConfig table{};
  BallConfig ball{};
  std::vector<ObjectConfig> objects{};
  CalibrationBoardConfig calibration_board{};
  LightingConfig lighting{};
  EyeCameraConfig cameras{};
  WorldCameraConfig world_camera{};
  /// Where the scenario came from (a file name or "<string>"); not a key.
  std::string source{"<built-in>"};
};

/// Loads a scenario file. Throws config::ConfigError naming file, line, column and key for a
/// bad value, and for an object placed inside the robot, the table or another object.
Scenario LoadScenario(const std::filesystem::path& file);
/// The same from YAML text; `name` stands for the file in messages.
Scenario LoadScenarioString(std::string_view text, const std::string& name);

/// The eye cameras' intrinsics (both eyes share them).
hal::CameraIntrinsics EyeIntrinsics(const EyeCameraConfig& cameras);
/// The kinematics a scenario's robot uses.
kinematics::IcubKinematics ScenarioKinematics(const RobotConfig& robot);

}  // namespace cubreach::sim

namespace cubreach::config {
template <>
struct Codec<sim::Colour> {
  static std::string TypeName();
  static void Load(const YAML::Node& node, sim::Colour* out, Context* ctx);
  static YAML::Node Dump(const sim::Colour& value);
};
template <>
struct EnumNames<sim::ObjectShape> {
  static constexpr std::array<std::pair<sim::ObjectShape, std::string_view>, 3> kNames{{
      {sim::ObjectShape::kSphere, "sphere"},
      {sim::ObjectShape::kBox, "box"},
      {sim::ObjectShape::kCylinder, "cylinder"},
  }};
};
#define CUBREACH_SIM_SCHEMA(T)               \
  template <>                                \
  struct Schema<sim::T> {                    \
    static void Describe(Fields<sim::T>* f); \
  };
CUBREACH_SIM_SCHEMA(PhysicsConfig)
CUBREACH_SIM_SCHEMA(MotorConfig)
CUBREACH_SIM_SCHEMA(MarkerConfig)
CUBREACH_SIM_SCHEMA(RobotConfig)
CUBREACH_SIM_SCHEMA(FloorConfig)
CUBREACH_SIM_SCHEMA(TableConfig)
CUBREACH_SIM_SCHEMA(BallConfig)
CUBREACH_SIM_SCHEMA(ObjectConfig)
CUBREACH_SIM_SCHEMA(BoardPoseConfig)
CUBREACH_SIM_SCHEMA(CalibrationBoardConfig)
CUBREACH_SIM_SCHEMA(LightConfig)
CUBREACH_SIM_SCHEMA(LightingConfig)
CUBREACH_SIM_SCHEMA(EyeCameraConfig)
CUBREACH_SIM_SCHEMA(WorldCameraConfig)
CUBREACH_SIM_SCHEMA(Scenario)
#undef CUBREACH_SIM_SCHEMA
}  // namespace cubreach::config
