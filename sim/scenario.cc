#include "sim/scenario.h"

#include <cmath>
#include <numbers>
#include <regex>
#include <set>

#include <fmt/format.h>

#include "core/config_checks.h"
#include "sim/placement.h"

namespace cubreach::sim {

namespace {
constexpr double kPi = std::numbers::pi;
double Rad(double deg) {
  return deg * kPi / 180.0;
}
double Deg(double rad) {
  return rad * 180.0 / kPi;
}
}  // namespace

std::vector<std::pair<std::string, Colour>> NamedColours() {
  return {
      {"red", {0.9, 0.1, 0.1}},      {"green", {0.1, 0.8, 0.1}},    {"blue", {0.1, 0.2, 0.9}},
      {"yellow", {0.95, 0.9, 0.1}},  {"cyan", {0.1, 0.85, 0.85}},   {"magenta", {0.85, 0.1, 0.85}},
      {"orange", {1.0, 0.5, 0.05}},  {"purple", {0.5, 0.15, 0.75}}, {"pink", {1.0, 0.6, 0.7}},
      {"brown", {0.55, 0.38, 0.22}}, {"white", {0.97, 0.97, 0.97}}, {"grey", {0.5, 0.5, 0.5}},
      {"black", {0.03, 0.03, 0.03}},
  };
}

namespace {
Colour Named(const std::string& name) {
  for (const auto& [n, c] : NamedColours()) {
    if (n == name) return c;
  }
  return {};
}
}  // namespace

RobotConfig::RobotConfig() {
  // Five markers on the right hand, in the hand frame (x towards the fingers, +z out of the
  // palm, −y the thumb's side): on the palm, on the back, on the back of the finger tips, and on
  // both sides, so that any view of the hand shows at least three of them.
  markers = {
      {"palm", Named("green"), {0.0, 0.0, -0.003}, 0.009},
      {"back", Named("blue"), {-0.01, 0.0, -0.047}, 0.009},
      {"fingertips", Named("yellow"), {0.08, 0.0, -0.042}, 0.009},
      {"thumb_side", Named("cyan"), {0.0, -0.038, -0.025}, 0.009},
      {"little_side", Named("magenta"), {0.02, 0.034, -0.042}, 0.009},
  };
  // Per-joint defaults: max velocities and torques of the iCub's boards, roughly.
  arm_motors.max_velocity_deg_s = {100, 100, 100, 100, 150, 150, 150};
  arm_motors.max_torque_nm = {12, 12, 8, 6, 1.5, 1.5, 1.5};
  head_motors.max_velocity_deg_s = {100, 100, 100, 200, 200, 200};
  head_motors.max_torque_nm = {4, 4, 4, 0.5, 0.5, 0.5};
  head_motors.reference_velocity_deg_s = 60.0;
  torso_motors.max_velocity_deg_s = {50, 50, 50};
  torso_motors.max_torque_nm = {40, 40, 40};
  torso_motors.reference_velocity_deg_s = 20.0;
}

LightingConfig::LightingConfig() {
  lights = {
      {{0.4, 0.3, 1.0}, 0.55, {1.0, 1.0, 1.0}},   // key light, above and in front
      {{-0.6, -0.8, 0.4}, 0.2, {1.0, 1.0, 1.0}},  // fill light from behind the right side
  };
}

hal::CameraIntrinsics EyeIntrinsics(const EyeCameraConfig& c) {
  hal::CameraIntrinsics k;
  k.width = c.width;
  k.height = c.height;
  // iCub_SIM's cameras have a 50° vertical field of view: fy = h/2 · cot(25°).
  const double f = 0.5 * c.height / std::tan(Rad(25.0));
  k.fy = c.fy.value_or(c.fx.value_or(f));
  k.fx = c.fx.value_or(k.fy);
  k.cx = c.cx.value_or(0.5 * c.width);
  k.cy = c.cy.value_or(0.5 * c.height);
  return k;
}

kinematics::IcubKinematics ScenarioKinematics(const RobotConfig& robot) {
  kinematics::IcubKinematics::Versions versions;
  versions.arm = kinematics::ParseHardwareVersion(robot.arm_version);
  versions.head = kinematics::ParseHardwareVersion(robot.head_version);
  kinematics::RobotPlacement placement;
  placement.p_WorldRoot =
      Eigen::Vector3d(robot.root_position[0], robot.root_position[1], robot.root_position[2]);
  return kinematics::IcubKinematics(versions, placement);
}

// ---------------------------------------------------------------------------------------------
// Loading.

namespace {

/// The node at a dotted key such as "objects[2].position" (undefined when absent).
YAML::Node NodeAt(const YAML::Node& root, const std::string& key) {
  YAML::Node node = root;
  static const std::regex kSegment(R"(([^.\[\]]+)|\[(\d+)\])");
  for (auto it = std::sregex_iterator(key.begin(), key.end(), kSegment);
       it != std::sregex_iterator(); ++it) {
    if (!node.IsDefined() || node.IsNull()) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node next;
    if ((*it)[1].matched) {
      if (!node.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
      next = node[(*it)[1].str()];
    } else {
      if (!node.IsSequence()) return YAML::Node(YAML::NodeType::Undefined);
      next = node[std::stoul((*it)[2].str())];
    }
    node.reset(next);
  }
  return node;
}

/// Locates a problem at its key, or at the deepest enclosing key present in the file.
[[noreturn]] void FailAt(const YAML::Node& root, const std::string& file, const std::string& key,
                         const std::string& message) {
  std::string k = key;
  YAML::Node at = NodeAt(root, k);
  while (!at.IsDefined() && !k.empty()) {
    const auto cut = k.find_last_of(".[");
    k = cut == std::string::npos ? "" : k.substr(0, cut);
    at.reset(k.empty() ? root : NodeAt(root, k));
  }
  config::Context ctx(file);
  ctx.Push(key);
  ctx.Fail(at.IsDefined() ? at : root, message);
}

Scenario LoadFromNode(const YAML::Node& root, const std::string& file) {
  config::Context ctx(file);
  Scenario scenario;
  config::Codec<Scenario>::Load(root, &scenario, &ctx);
  scenario.source = file;
  if (std::optional<PlacementProblem> problem = FindPlacementProblem(scenario)) {
    FailAt(root, file, problem->key, problem->message);
  }
  return scenario;
}

}  // namespace

Scenario LoadScenario(const std::filesystem::path& file) {
  return LoadFromNode(config::ParseYamlFile(file), file.string());
}

Scenario LoadScenarioString(std::string_view text, const std::string& name) {
  return LoadFromNode(config::ParseYaml(text, name), name);
}

}  // namespace cubreach::sim

// ---------------------------------------------------------------------------------------------
// Schemas.

namespace cubreach::config {

using namespace cubreach::sim;  // NOLINT: the schema bodies name many sim types

std::string Codec<Colour>::TypeName() {
  return "a colour name or a list [r, g, b] of numbers in [0, 1]";
}

void Codec<Colour>::Load(const YAML::Node& node, Colour* out, Context* ctx) {
  if (node.IsScalar()) {
    for (const auto& [name, colour] : NamedColours()) {
      if (node.Scalar() == name) {
        *out = colour;
        return;
      }
    }
    std::string names;
    for (const auto& [name, colour] : NamedColours()) names += (names.empty() ? "" : ", ") + name;
    ctx->Fail(node, fmt::format("unknown colour '{}'; expected one of {} or [r, g, b]",
                                node.Scalar(), names));
  }
  std::array<double, 3> rgb{};
  Codec<std::array<double, 3>>::Load(node, &rgb, ctx);
  for (std::size_t i = 0; i < 3; ++i) {
    if (!(rgb[i] >= 0.0 && rgb[i] <= 1.0)) {
      ctx->Push(fmt::format("[{}]", i));
      ctx->Fail(node[i], fmt::format("expected a colour component in [0, 1], got {}", rgb[i]));
    }
  }
  *out = Colour{rgb[0], rgb[1], rgb[2]};
}

YAML::Node Codec<Colour>::Dump(const Colour& value) {
  for (const auto& [name, colour] : NamedColours()) {
    if (colour == value) return YAML::Node(name);
  }
  return Codec<std::array<double, 3>>::Dump({value.r, value.g, value.b});
}

namespace {

/// Checks a list of joint angles in degrees against board joints.
std::optional<std::string> CheckJointsDeg(std::span<const double> values_deg,
                                          const std::vector<kinematics::BoardJoint>& joints) {
  for (std::size_t i = 0; i < values_deg.size() && i < joints.size(); ++i) {
    const double v = Rad(values_deg[i]);
    if (!(v >= joints[i].min_position - 1e-12 && v <= joints[i].max_position + 1e-12)) {
      return fmt::format("element {} ({}) is {}°, expected within [{:.1f}°, {:.1f}°]", i,
                         joints[i].name, values_deg[i], Deg(joints[i].min_position),
                         Deg(joints[i].max_position));
    }
  }
  return std::nullopt;
}

std::optional<kinematics::HardwareVersion> TryVersion(const std::string& text) {
  try {
    const auto v = kinematics::ParseHardwareVersion(text);
    kinematics::MakeArm(kinematics::Side::kRight, v);
    return v;
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
}

struct VersionCheck {
  std::optional<std::string> operator()(const std::string& text) const {
    if (TryVersion(text)) return std::nullopt;
    return fmt::format("expected an iKin hardware version 1.x or 2.x (e.g. 2.0, 1.7), got '{}'",
                       text);
  }
};

struct PerJoint {
  std::size_t n;
  std::optional<std::string> operator()(const std::vector<double>& v) const {
    if (!v.empty() && v.size() != n) {
      return fmt::format("expected {} values (one per joint) or an empty list, got {}", n,
                         v.size());
    }
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!(v[i] > 0.0)) return fmt::format("expected values > 0, element {} is {}", i, v[i]);
    }
    return std::nullopt;
  }
};

}  // namespace

void Schema<PhysicsConfig>::Describe(Fields<PhysicsConfig>* f) {
  f->Add("step_s", &PhysicsConfig::step_s, "ODE integration step [s]", Range{1e-5, 0.01});
  f->Add("gravity", &PhysicsConfig::gravity, "Gravity in the world frame [m/s²]",
         EachInRange{-100.0, 100.0});
  f->Add("erp", &PhysicsConfig::erp, "Joint error reduction parameter", Range{0.01, 1.0});
  f->Add("cfm", &PhysicsConfig::cfm, "Joint constraint force mixing", Range{0.0, 1e-2});
  f->Add("contact_friction", &PhysicsConfig::contact_friction, "Coulomb friction of contacts",
         Range{0.0, 10.0});
  f->Add("contact_erp", &PhysicsConfig::contact_erp, "Contact error reduction", Range{0.01, 1.0});
  f->Add("contact_cfm", &PhysicsConfig::contact_cfm, "Contact softness", Range{0.0, 1.0});
  f->Add("contact_bounce", &PhysicsConfig::contact_bounce, "Restitution of contacts",
         Range{0.0, 1.0});
  f->Add("stop_margin_deg", &PhysicsConfig::stop_margin_deg,
         "Mechanical stops sit this far inside the published joint limits [deg]", Range{0.0, 5.0});
  f->Add("max_linear_speed", &PhysicsConfig::max_linear_speed,
         "A body faster than this means the physics blew up [m/s]", Positive{});
  f->Add("max_angular_speed", &PhysicsConfig::max_angular_speed,
         "A body spinning faster than this means the physics blew up [rad/s]", Positive{});
}

void Schema<MotorConfig>::Describe(Fields<MotorConfig>* f) {
  f->Add("max_velocity_deg_s", &MotorConfig::max_velocity_deg_s,
         "Velocity limit of each joint [deg/s]; empty = the group's defaults");
  f->Add("max_torque_nm", &MotorConfig::max_torque_nm,
         "Torque limit of each joint [N·m]; empty = the group's defaults");
  f->Add("reference_velocity_deg_s", &MotorConfig::reference_velocity_deg_s,
         "Speed of position-mode moves until a client sets its own [deg/s]", Positive{});
  f->Add("max_acceleration_deg_s2", &MotorConfig::max_acceleration_deg_s2,
         "Acceleration limit of the trajectory generator [deg/s²]", Positive{});
  f->Add("position_gain", &MotorConfig::position_gain,
         "Gain of the position loop [1/s] (velocity per unit position error)", Range{1.0, 200.0});
  f->Add("idle_damping_nms", &MotorConfig::idle_damping_nms,
         "Viscous joint friction when idle or disabled [N·m·s/rad] (the gearbox's backdrive)",
         Range{0.0, 100.0});
  f->Add("idle_friction_nm", &MotorConfig::idle_friction_nm,
         "Joint friction when idle or disabled [N·m]", Range{0.0, 100.0});
  f->Add("velocity_timeout_s", &MotorConfig::velocity_timeout_s,
         "Velocity mode stops when no command came for this long [s]; 0 = never",
         Range{0.0, 100.0});
}

void Schema<MarkerConfig>::Describe(Fields<MarkerConfig>* f) {
  f->Add("name", &MarkerConfig::name, "Marker name", NonEmpty{}, Required{});
  f->Add("colour", &MarkerConfig::colour, "Marker colour");
  f->Add("position", &MarkerConfig::position, "Centre in the hand frame [m]",
         EachInRange{-0.2, 0.2});
  f->Add("radius", &MarkerConfig::radius, "Radius [m]", Range{0.002, 0.03});
}

void Schema<RobotConfig>::Describe(Fields<RobotConfig>* f) {
  f->Add("root_position", &RobotConfig::root_position,
         "Root frame origin in the world, p_WorldRoot [m] (iCub_SIM: -0.026, 0, 0.5976)",
         EachInRange{-10.0, 10.0});
  f->Add("arm_version", &RobotConfig::arm_version, "iKin version of the arm and torso chains",
         VersionCheck{});
  f->Add("head_version", &RobotConfig::head_version, "iKin version of the eye chains",
         VersionCheck{});
  f->Add("left_arm", &RobotConfig::left_arm, "Simulate the left arm too");
  f->Add("torso_locked", &RobotConfig::torso_locked,
         "Hold the torso at torso_deg and refuse torso commands");
  f->Add("torso_deg", &RobotConfig::torso_deg, "Initial torso angles: yaw, roll, pitch [deg]");
  f->Add("right_arm_deg", &RobotConfig::right_arm_deg,
         "Initial right arm angles, board order [deg]");
  f->Add("left_arm_deg", &RobotConfig::left_arm_deg, "Initial left arm angles, board order [deg]");
  f->Add("head_deg", &RobotConfig::head_deg,
         "Initial head: neck pitch, roll, yaw, eyes tilt, version, vergence [deg]");
  f->Add(
      "markers", &RobotConfig::markers,
      "Coloured markers on the right hand (the left hand, when simulated, carries them mirrored)",
      NonEmpty{});
  f->Add("arm_motors", &RobotConfig::arm_motors, "Motor boards of the arms");
  f->Add("head_motors", &RobotConfig::head_motors, "Motor boards of the head");
  f->Add("torso_motors", &RobotConfig::torso_motors, "Motor boards of the torso");
  f->Add("colour", &RobotConfig::colour, "Colour of the robot's covers");
  f->Validate([](const RobotConfig& r) -> std::optional<Problem> {
    const auto arm = TryVersion(r.arm_version), head = TryVersion(r.head_version);
    if (!arm || !head) return std::nullopt;  // reported by the field check
    if (auto p = CheckJointsDeg(r.torso_deg, kinematics::TorsoBoardJoints(*arm))) {
      return Problem{"torso_deg", *p};
    }
    if (auto p = CheckJointsDeg(r.right_arm_deg,
                                kinematics::ArmBoardJoints(kinematics::Side::kRight, *arm))) {
      return Problem{"right_arm_deg", *p};
    }
    if (auto p = CheckJointsDeg(r.left_arm_deg,
                                kinematics::ArmBoardJoints(kinematics::Side::kLeft, *arm))) {
      return Problem{"left_arm_deg", *p};
    }
    if (auto p = CheckJointsDeg(r.head_deg, kinematics::HeadBoardJoints(*head))) {
      return Problem{"head_deg", *p};
    }
    std::set<std::string> names;
    for (const MarkerConfig& m : r.markers) {
      if (!names.insert(m.name).second) {
        return Problem{"markers", fmt::format("marker name '{}' is used twice", m.name)};
      }
    }
    if (r.markers.size() > 16) return Problem{"markers", "expected at most 16 markers"};
    for (const auto& [key, motors, n] :
         {std::tuple{"arm_motors", &r.arm_motors, std::size_t{7}},
          std::tuple{"head_motors", &r.head_motors, std::size_t{6}},
          std::tuple{"torso_motors", &r.torso_motors, std::size_t{3}}}) {
      if (auto p = PerJoint{n}(motors->max_velocity_deg_s)) {
        return Problem{key, fmt::format("max_velocity_deg_s: {}", *p)};
      }
      if (auto p = PerJoint{n}(motors->max_torque_nm)) {
        return Problem{key, fmt::format("max_torque_nm: {}", *p)};
      }
    }
    return std::nullopt;
  });
}

void Schema<FloorConfig>::Describe(Fields<FloorConfig>* f) {
  f->Add("colour_a", &FloorConfig::colour_a, "Floor colour (checker tiles a)");
  f->Add("colour_b", &FloorConfig::colour_b, "Floor colour (checker tiles b)");
  f->Add("tile_m", &FloorConfig::tile_m, "Checker tile size [m]; 0 = plain", Range{0.0, 100.0});
}

void Schema<TableConfig>::Describe(Fields<TableConfig>* f) {
  f->Add("enabled", &TableConfig::enabled, "Put a table in front of the robot");
  f->Add("top_centre", &TableConfig::top_centre, "Centre of the top surface [m]",
         EachInRange{-10.0, 10.0});
  f->Add("top_size", &TableConfig::top_size, "Size of the top along x and y [m]",
         EachInRange{0.05, 10.0});
  f->Add("thickness", &TableConfig::thickness, "Thickness of the top [m]", Range{0.005, 0.5});
  f->Add("leg_width", &TableConfig::leg_width, "Width of the legs [m]", Range{0.005, 0.5});
  f->Add("colour", &TableConfig::colour, "Colour");
  f->Validate([](const TableConfig& t) -> std::optional<Problem> {
    if (t.enabled && t.top_centre[2] < t.thickness) {
      return Problem{"top_centre", fmt::format("the top at z = {} m would sink into the floor "
                                               "(thickness {} m)",
                                               t.top_centre[2], t.thickness)};
    }
    if (2.0 * t.leg_width > std::min(t.top_size[0], t.top_size[1])) {
      return Problem{"leg_width", "the legs are wider than half the top"};
    }
    return std::nullopt;
  });
}

void Schema<BallConfig>::Describe(Fields<BallConfig>* f) {
  f->Add("enabled", &BallConfig::enabled, "Put the ball in the scene");
  f->Add("colour", &BallConfig::colour, "Colour");
  f->Add("radius", &BallConfig::radius, "Radius [m]", Range{0.005, 0.5});
  f->Add("position", &BallConfig::position, "Centre in the world [m]", EachInRange{-10.0, 10.0});
  f->Add("mass", &BallConfig::mass, "Mass [kg]", Range{1e-4, 100.0});
  f->Add("fixed", &BallConfig::fixed, "Hold the ball in place instead of letting it roll");
}

void Schema<ObjectConfig>::Describe(Fields<ObjectConfig>* f) {
  f->Add("name", &ObjectConfig::name, "Object name", NonEmpty{}, Required{});
  f->Add("shape", &ObjectConfig::shape, "sphere, box or cylinder");
  f->Add("size", &ObjectConfig::size,
         "sphere: [radius]; box: [x, y, z]; cylinder: [radius, length] [m]");
  f->Add("position", &ObjectConfig::position, "Centre in the world [m]", EachInRange{-10.0, 10.0});
  f->Add("rotation_deg", &ObjectConfig::rotation_deg, "Roll, pitch, yaw [deg]");
  f->Add("colour", &ObjectConfig::colour, "Colour");
  f->Add("mass", &ObjectConfig::mass, "Mass [kg]", Range{1e-4, 1000.0});
  f->Add("fixed", &ObjectConfig::fixed, "Static (does not move)");
  f->Validate([](const ObjectConfig& o) -> std::optional<Problem> {
    const std::size_t n = o.shape == ObjectShape::kSphere ? 1
                          : o.shape == ObjectShape::kBox  ? 3
                                                          : 2;
    if (o.size.size() != n) {
      return Problem{"size", fmt::format("a {} needs {} size value{}, got {}", NameOf(o.shape), n,
                                         n == 1 ? "" : "s", o.size.size())};
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (!(o.size[i] >= 0.002 && o.size[i] <= 5.0)) {
        return Problem{"size",
                       fmt::format("element {} is {} m, expected within [0.002, 5]", i, o.size[i])};
      }
    }
    return std::nullopt;
  });
}

void Schema<BoardPoseConfig>::Describe(Fields<BoardPoseConfig>* f) {
  f->Add("position", &BoardPoseConfig::position, "Centre of the inner corners in the world [m]",
         EachInRange{-10.0, 10.0});
  f->Add("rotation_deg", &BoardPoseConfig::rotation_deg,
         "Roll, pitch, yaw [deg]; at zero the face looks up, pitch -90 turns it to the robot");
}

void Schema<CalibrationBoardConfig>::Describe(Fields<CalibrationBoardConfig>* f) {
  f->Add("enabled", &CalibrationBoardConfig::enabled, "Put the chessboard in the scene");
  f->Add("inner_corners", &CalibrationBoardConfig::inner_corners,
         "Corners where four squares meet, along the board's x and y (OpenCV's pattern size)",
         EachInRange{2, 40});
  f->Add("square_m", &CalibrationBoardConfig::square_m, "Side of a square [m]", Range{0.002, 0.5});
  f->Add("margin_m", &CalibrationBoardConfig::margin_m, "White border beyond the outer squares [m]",
         Range{0.0, 0.5});
  f->Add("poses", &CalibrationBoardConfig::poses, "Where the board is held, in turn",
         MaxSize{1000, "poses"});
  f->Add("head_poses_deg", &CalibrationBoardConfig::head_poses_deg,
         "Head postures taken in turn, board order [deg] (empty: the head is left alone)",
         MaxSize{1000, "postures"});
  f->Add("hold_s", &CalibrationBoardConfig::hold_s, "Simulated time at each pose [s]",
         Range{0.001, 3600.0});
  f->Validate([](const CalibrationBoardConfig& b) -> std::optional<Problem> {
    if (b.enabled && b.poses.empty()) return Problem{"poses", "expected at least one pose"};
    return std::nullopt;
  });
}

void Schema<LightConfig>::Describe(Fields<LightConfig>* f) {
  f->Add("direction", &LightConfig::direction, "Direction towards the light (world frame)");
  f->Add("diffuse", &LightConfig::diffuse, "Diffuse intensity", Range{0.0, 2.0});
  f->Add("colour", &LightConfig::colour, "Colour of the light");
  f->Validate([](const LightConfig& l) -> std::optional<Problem> {
    const double n = std::hypot(l.direction[0], l.direction[1], l.direction[2]);
    if (n > 1e-9) return std::nullopt;
    return Problem{"direction", "expected a non-zero direction"};
  });
}

void Schema<LightingConfig>::Describe(Fields<LightingConfig>* f) {
  f->Add("ambient", &LightingConfig::ambient, "Ambient intensity", Range{0.0, 1.0});
  f->Add("lights", &LightingConfig::lights, "Directional lights (at most 4)");
  f->Add("background", &LightingConfig::background, "Colour of the sky and walls");
  f->Validate([](const LightingConfig& l) -> std::optional<Problem> {
    if (l.lights.size() <= 4) return std::nullopt;
    return Problem{"lights", fmt::format("at most 4 lights, got {}", l.lights.size())};
  });
}

void Schema<EyeCameraConfig>::Describe(Fields<EyeCameraConfig>* f) {
  f->Add("width", &EyeCameraConfig::width, "Image width [px]", Range{16, 4096});
  f->Add("height", &EyeCameraConfig::height, "Image height [px]", Range{16, 4096});
  f->Add("fx", &EyeCameraConfig::fx, "Focal length [px]; null = from a 50° vertical FOV");
  f->Add("fy", &EyeCameraConfig::fy, "Focal length [px]; null = fx, or from a 50° vertical FOV");
  f->Add("cx", &EyeCameraConfig::cx, "Principal point [px]; null = width / 2");
  f->Add("cy", &EyeCameraConfig::cy, "Principal point [px]; null = height / 2");
  f->Add("rate_hz", &EyeCameraConfig::rate_hz, "Frames per second of simulated time",
         Range{0.1, 1000.0});
  f->Add("noise_stddev", &EyeCameraConfig::noise_stddev,
         "Gaussian pixel noise, standard deviation [grey levels]", Range{0.0, 100.0});
  f->Add("msaa_samples", &EyeCameraConfig::msaa_samples, "Anti-aliasing samples (1 = none)",
         Range{1, 16});
  f->Add("near_m", &EyeCameraConfig::near_m, "Near clipping plane [m]", Range{0.001, 1.0});
  f->Add("far_m", &EyeCameraConfig::far_m, "Far clipping plane [m]", Range{0.1, 1000.0});
  f->Validate([](const EyeCameraConfig& c) -> std::optional<Problem> {
    for (const auto& [key, v] : {std::pair{"fx", c.fx}, std::pair{"fy", c.fy}}) {
      if (v && !(*v > 0.0)) return Problem{key, fmt::format("expected a value > 0, got {}", *v)};
    }
    if (c.far_m <= c.near_m) return Problem{"far_m", "expected far_m > near_m"};
    return std::nullopt;
  });
}

void Schema<WorldCameraConfig>::Describe(Fields<WorldCameraConfig>* f) {
  f->Add("position", &WorldCameraConfig::position, "Camera centre in the world [m]");
  f->Add("look_at", &WorldCameraConfig::look_at, "Point it looks at [m]");
  f->Add("width", &WorldCameraConfig::width, "Image width [px]", Range{16, 4096});
  f->Add("height", &WorldCameraConfig::height, "Image height [px]", Range{16, 4096});
  f->Add("vertical_fov_deg", &WorldCameraConfig::vertical_fov_deg, "Vertical field of view [deg]",
         Range{5.0, 150.0});
  f->Validate([](const WorldCameraConfig& c) -> std::optional<Problem> {
    const double d = std::hypot(c.look_at[0] - c.position[0], c.look_at[1] - c.position[1],
                                c.look_at[2] - c.position[2]);
    if (d > 1e-6) return std::nullopt;
    return Problem{"look_at", "expected a point away from the camera's position"};
  });
}

void Schema<Scenario>::Describe(Fields<Scenario>* f) {
  f->Add("name", &Scenario::name, "Scenario name", NonEmpty{});
  f->Add("description", &Scenario::description, "What the scenario shows");
  f->Add("seed", &Scenario::seed, "Seed of the pixel noise; same scenario and seed, same run");
  f->Add("physics", &Scenario::physics, "ODE settings");
  f->Add("robot", &Scenario::robot, "The robot: placement, initial pose, motors, markers");
  f->Add("floor", &Scenario::floor, "The floor");
  f->Add("table", &Scenario::table, "The table");
  f->Add("ball", &Scenario::ball, "The ball");
  // Each object is a body that the placement check (pairwise, through ODE) and every step
  // collide with the others: 64 is ample for a table scene and keeps that check short.
  f->Add("objects", &Scenario::objects, "Extra objects (at most 64)",
         MaxSize{64, "bodies of a table scene"});
  f->Add("calibration_board", &Scenario::calibration_board,
         "A chessboard moved through poses, for camera calibration");
  f->Add("lighting", &Scenario::lighting, "Ambient and directional lights");
  f->Add("cameras", &Scenario::cameras, "The eye cameras");
  f->Add("world_camera", &Scenario::world_camera, "The world-view camera for reports");
}

}  // namespace cubreach::config
