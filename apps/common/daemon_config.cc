#include "apps/common/daemon_config.h"

#include <grp.h>
#include <sys/un.h>

#include <array>
#include <span>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "drivers/cv_camera/opencv_stereo_camera.h"
#include "drivers/dds_camera/dds_stereo_camera.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "hal/fake/fake_robot.h"
#include "kinematics/icub.h"
#include "sim/sim_robot.h"

namespace cubreach::app {

DaemonConfig LoadDaemonConfig(const std::filesystem::path& file) {
  DaemonConfig config = config::LoadFile<DaemonConfig>(file);
  hal::Robots().Check(config.robot);
  if (config.cameras.backend != kRobotCameras) {
    hal::Cameras().Check(config.cameras);
  } else if (config.cameras.options.node.IsMap() && config.cameras.options.node.size() > 0) {
    // The robot backend's own cameras have no options: a key given here is a mistake (an
    // option meant for a camera backend), refused as any backend refuses an unknown one.
    const auto first = config.cameras.options.node.begin();
    const std::string key = first->first.IsScalar() ? first->first.Scalar() : "?";
    const YAML::Mark mark = first->first.Mark();
    throw config::ConfigError(
        file.string(), mark.line + 1, mark.column + 1,
        config.cameras.options.key + "." + config::Excerpt(key),
        fmt::format("unknown key '{}'; the cameras of `backend: {}` (the robot backend's own) "
                    "take no options",
                    config::Excerpt(key), kRobotCameras));
  }
  ValidateDaemonConfig(file, config);
  return config;
}

config::ConfigError ConfigErrorAt(const std::filesystem::path& file, const std::string& key,
                                  const std::string& message) {
  int line = 0;
  int column = 0;
  try {
    YAML::Node node = config::ParseYamlFile(file);
    std::size_t at = 0;
    while (node && at < key.size()) {
      const std::size_t end = key.find_first_of(".[", at);
      const std::string name = key.substr(at, end == std::string::npos ? end : end - at);
      if (!name.empty()) node.reset(node[name]);
      at = end == std::string::npos ? key.size() : end + 1;
      if (end != std::string::npos && key[end] == '[') {
        const std::size_t close = key.find(']', at);
        node.reset(node[std::stoul(key.substr(at, close - at))]);
        at = close + 1 < key.size() && key[close + 1] == '.' ? close + 2 : close + 1;
      }
    }
    if (node && node.Mark().line >= 0) {
      line = node.Mark().line + 1;
      column = node.Mark().column + 1;
    }
  } catch (const std::exception&) {
    // Loaded a moment ago; if it went since, the message says enough without a line.
  }
  return config::ConfigError(file.string(), line, column, key, message);
}

namespace {
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

// Each of `values_deg` inside the range of the board joint of the same index.
void CheckInJointRanges(const std::filesystem::path& file, const std::string& key,
                        std::span<const double> values_deg,
                        const std::vector<kinematics::BoardJoint>& joints) {
  for (std::size_t i = 0; i < values_deg.size() && i < joints.size(); ++i) {
    const double lo = joints[i].min_position * kDegPerRad;
    const double hi = joints[i].max_position * kDegPerRad;
    if (!(values_deg[i] >= lo && values_deg[i] <= hi)) {
      throw ConfigErrorAt(file, fmt::format("{}[{}]", key, i),
                          fmt::format("{} deg is outside the range of {} ({:.1f} to {:.1f} deg)",
                                      values_deg[i], joints[i].name, lo, hi));
    }
  }
}
}  // namespace

void ValidateDaemonConfig(const std::filesystem::path& file, const DaemonConfig& config) {
  const control::ControllerConfig& c = config.controller;
  if (c.arm_side != kinematics::Side::kRight) {
    throw ConfigErrorAt(file, "controller.arm_side",
                        "cubreachd reaches with the right arm only (its groups, babbling and "
                        "model are the right arm's); a config that names the left arm is "
                        "refused rather than moving the right one");
  }
  CheckInJointRanges(file, "controller.fixed_head_deg", c.fixed_head_deg,
                     kinematics::HeadBoardJoints());
  CheckInJointRanges(file, "controller.torso_deg", c.torso_deg, kinematics::TorsoBoardJoints());
  const std::vector<kinematics::BoardJoint> arm =
      kinematics::ArmBoardJoints(kinematics::Side::kRight);
  for (const auto& [key, box] :
       std::array{std::pair{"controller.arm_box_min_deg", &c.arm_box_min_deg},
                  std::pair{"controller.arm_box_max_deg", &c.arm_box_max_deg}}) {
    if (!box->empty() && box->size() != static_cast<std::size_t>(control::kNumModelJoints)) {
      throw ConfigErrorAt(file, key,
                          fmt::format("has {} values; the box needs one per modelled joint ({})",
                                      box->size(), control::kNumModelJoints));
    }
    CheckInJointRanges(file, key, *box, arm);
  }
  if (c.arm_box_min_deg.size() == c.arm_box_max_deg.size()) {
    for (std::size_t j = 0; j < c.arm_box_min_deg.size(); ++j) {
      if (!(c.arm_box_min_deg[j] < c.arm_box_max_deg[j])) {
        throw ConfigErrorAt(
            file, fmt::format("controller.arm_box_max_deg[{}]", j),
            fmt::format("{} deg is not above arm_box_min_deg[{}] = {} deg: the box is empty",
                        c.arm_box_max_deg[j], j, c.arm_box_min_deg[j]));
      }
    }
  }
  if (!c.hand_markers_m.empty() &&
      c.hand_markers_m.size() != static_cast<std::size_t>(control::kNumMarkers)) {
    throw ConfigErrorAt(file, "controller.hand_markers_m",
                        fmt::format("has {} positions; give one per marker ({}) or none",
                                    c.hand_markers_m.size(), control::kNumMarkers));
  }
  if (!config.control.group.empty() && ::getgrnam(config.control.group.c_str()) == nullptr) {
    throw ConfigErrorAt(
        file, "control.group",
        fmt::format("no group '{}' on this machine (getent group {} finds none)",
                    config::Excerpt(config.control.group), config::Excerpt(config.control.group)));
  }
  if (config.dds.enabled && dds::Publishes(config.dds, dds::kMarkersTopic)) {
    const std::vector<std::string> names = MarkerNames(config.vision);
    for (std::size_t m = 0; m < names.size(); ++m) {
      if (names[m].empty() || !dds::RosNameSafe(names[m]) ||
          names[m].find('/') != std::string::npos) {
        throw ConfigErrorAt(
            file, fmt::format("vision.objects[{}].color", m + 1),
            fmt::format("'{}' names the marker's topic cubreach/markers/{}: letters, digits and "
                        "'_' only (or leave markers out of dds.topics)",
                        config::Excerpt(names[m]), config::Excerpt(names[m])));
      }
    }
  }
  constexpr std::size_t kSunPathBytes = sizeof(sockaddr_un::sun_path) - 1;
  if (config.control.socket.string().size() > kSunPathBytes) {
    throw ConfigErrorAt(file, "control.socket",
                        fmt::format("is {} bytes long; a Unix socket's path holds at most {}",
                                    config.control.socket.string().size(), kSunPathBytes));
  }
}

std::vector<std::string> MarkerNames(const VisionConfig& vision) {
  std::vector<std::string> names;
  if (vision.objects.size() != static_cast<std::size_t>(1 + control::kNumMarkers)) return names;
  for (int m = 1; m <= control::kNumMarkers; ++m) {
    names.push_back(vision.objects[static_cast<std::size_t>(m)].color);
  }
  return names;
}

std::string EffectiveConfig(const DaemonConfig& config) {
  YAML::Node root = config::Codec<DaemonConfig>::Dump(config);
  root["robot"]["options"] = YAML::Load(hal::Robots().Check(config.robot));
  if (config.cameras.backend != kRobotCameras) {
    root["cameras"]["options"] = YAML::Load(hal::Cameras().Check(config.cameras));
  }
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

std::string DocumentBackendOptions(std::string_view name) {
  RegisterBackends();
  if (name == kRobotCameras) {
    return fmt::format("# cameras backend '{}': the robot backend's own cameras; no options\n",
                       kRobotCameras);
  }
  auto document = [](std::string_view kind, const auto& entry) {
    return fmt::format("# {} backend '{}': {}\n{}", kind, entry.name, entry.description,
                       entry.document ? entry.document() : "# (no documented options)\n");
  };
  if (hal::Robots().Has(name)) return document("robot", hal::Robots().Get(name));
  if (hal::Cameras().Has(name)) return document("cameras", hal::Cameras().Get(name));
  std::vector<std::string> known = hal::Robots().names();
  known.emplace_back(kRobotCameras);
  for (const std::string& camera : hal::Cameras().names()) known.push_back(camera);
  throw std::invalid_argument(fmt::format("unknown backend '{}'; known: {}", config::Excerpt(name),
                                          fmt::join(known, ", ")));
}

void RegisterBackends() {
  static const bool once = [] {
    hal::fake::RegisterBackend();
    sim::RegisterBackend();
    icub_can::RegisterBackends();   // can, replay
    shm_camera::RegisterBackend();  // the shm camera
    cv_camera::RegisterBackends();  // opencv, files
    dds_camera::RegisterBackend();  // the dds camera (sensor_msgs/Image topics)
    return true;
  }();
  (void)once;
}

}  // namespace cubreach::app

namespace cubreach::config {
void Schema<app::ControlConfig>::Describe(Fields<app::ControlConfig>* f) {
  using C = app::ControlConfig;
  f->Add("socket", &C::socket, "Path of the control socket (a local Unix socket, mode 0660)",
         NonEmpty{});
  f->Add("group", &C::group,
         "Group whose members may use the socket besides the daemon's user and root; empty = none");
  f->Add("max_clients", &C::max_clients,
         "Connections served at once (two more are kept for hold, idle and shutdown)",
         Range{1, 64});
  f->Add("idle_timeout_s", &C::idle_timeout_s, "A connection silent this long is closed [s]",
         Range{0.1, 86400.0});
  f->Add("request_timeout_s", &C::request_timeout_s,
         "A request line begun must end within this, else the connection is closed [s]",
         Range{0.01, 60.0});
}

void Schema<app::RecordingConfig>::Describe(Fields<app::RecordingConfig>* f) {
  using R = app::RecordingConfig;
  f->Add("dir", &R::dir,
         "Folder under which `record start` (without a folder) makes one per recording, named "
         "by the UTC time",
         NonEmpty{});
  f->Add("every_n_cycles", &R::every_n_cycles, "Record one cycle in this many", Range{1, 1000000});
}

void Schema<app::VisionConfig>::Describe(Fields<app::VisionConfig>* f) {
  using V = app::VisionConfig;
  // Tunable but the grab timeout: the vision thread's loop is built on it.
  f->Add("colors", &V::colors,
         "Colour database file (e.g. a demo run's colors.yaml); empty = no vision thread",
         Tunable{});
  f->Add(
      "objects", &V::objects,
      "Objects to detect: the ball first, then the five hand markers in the model's order",
      [](const std::vector<vision::ObjectConfig>& v) -> std::optional<std::string> {
        if (v.empty() || v.size() == 6) return std::nullopt;
        return fmt::format("{} objects; the ball and five markers (6) are needed", v.size());
      },
      Tunable{});
  f->Add("method", &V::method, "Ellipse fitter: edfe, b2ac or halir-flusser", Tunable{});
  f->Add("search_windows", &V::search_windows,
         "Search around the controller's predictions instead of the whole frame", Tunable{});
  f->Add("window_half_size_px", &V::window_half_size_px, "Half the side of a search window [px]",
         Range{5.0, 1000.0}, Tunable{});
  f->Add("grab_timeout_s", &V::grab_timeout_s, "Longest wait for a frame [s]", Range{0.001, 10.0});
}

void Schema<app::ModelConfig>::Describe(Fields<app::ModelConfig>* f) {
  f->Add("file", &app::ModelConfig::file,
         "Forward-model bundle: loaded at start when it exists, written by `train`; empty = "
         "none");
  f->Add("dataset", &app::ModelConfig::dataset,
         "Babbling dataset `babble` appends to and `train` trains on; empty = no babbling");
  f->Add("training", &app::ModelConfig::training, "The training recipe of `train`");
  f->Add("adapt_online", &app::ModelConfig::adapt_online,
         "Adapt the model by RLS from what the eyes see while reaching");
  f->Add("adapted_file", &app::ModelConfig::adapted_file,
         "Where the adapted model is kept (every 10 s while adapting, and at exit); loaded "
         "instead of `file` when it exists, removed by `train`; empty = memory only");
  f->Add("locate_unseen_markers", &app::ModelConfig::locate_unseen_markers,
         "Train also on markers located from the others where the eyes saw them not");
}

void Schema<app::ActivityConfig>::Describe(Fields<app::ActivityConfig>* f) {
  using A = app::ActivityConfig;
  f->Add("reach_timeout_s", &A::reach_timeout_s, "A reach still running after this fails [s]",
         Range{0.1, 3600.0});
  f->Add("servo_from_box_centre", &A::servo_from_box_centre,
         "Send the arm to the servo box's centre while tracking and before servoing");
  f->Add("predict_reach", &A::predict_reach,
         "Refuse a ball reach that the servo rolled out on the model does not reach");
  f->Add("unreachable_px", &A::unreachable_px,
         "The rollout is refused when it stalls this far short of the target [px]",
         Range{0.1, 1000.0});
  f->Add("targets_dir", &A::targets_dir,
         "The only folder `reach pose FILE` reads from (FILE relative to it or inside it; "
         "regular files, no links followed)");
}

void Schema<app::DaemonConfig>::Describe(Fields<app::DaemonConfig>* f) {
  f->Add("loop", &app::DaemonConfig::loop, "The fixed-rate control loop");
  f->Add("realtime", &app::DaemonConfig::realtime, "Real-time set-up of the loop thread");
  f->Add("logging", &app::DaemonConfig::logging, "Log level and sinks");
  f->Add("robot", &app::DaemonConfig::robot, "Which robot backend drives the joints");
  f->Add("control", &app::DaemonConfig::control, "The control socket");
  f->Add("safety", &app::DaemonConfig::safety,
         "The fault monitor: what faults the daemon and what the arm does then", Tunable{});
  f->Add("limits", &app::DaemonConfig::limits,
         "Set-point limits of every joint group (inside the robot's own joint and speed limits)",
         Tunable{});
  f->Add("recording", &app::DaemonConfig::recording, "The per-cycle recorder");
  f->Add("cameras", &app::DaemonConfig::cameras,
         "The stereo cameras: `robot` (the robot backend's own) or a camera backend");
  f->Add("vision", &app::DaemonConfig::vision, "The vision thread: colours and objects");
  f->Add("model", &app::DaemonConfig::model, "The learnt forward model");
  f->Add("controller", &app::DaemonConfig::controller, "The tracking and reaching controller");
  f->Add("activities", &app::DaemonConfig::activities, "Tracking and reaching");
  f->Add("babbling", &app::DaemonConfig::babbling,
         "Motor babbling: the joint box, settling, capture; num_poses for `babble` alone");
  f->Add("dds", &app::DaemonConfig::dds,
         "ROS 2 over DDS: the domain, the interface and the topics published");
}
}  // namespace cubreach::config
