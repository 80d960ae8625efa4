#pragma once

/// @file
/// The configuration file of cubreachd (and of `cubreach config check`): one typed schema for
/// every section; defaults live in the structs' initialisers and are printed by
/// `cubreach config defaults`.

#include <filesystem>

#include "apps/common/demo_config.h"
#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/safety/fault_monitor.h"
#include "control/safety/setpoint_limiter.h"
#include "core/config_schema.h"
#include "core/log.h"
#include "dds/dds_config.h"
#include "hal/backend_registry.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"
#include "vision/detection.h"

namespace cubreach::app {

/// The control socket (the socket file is created with mode 0660).
struct ControlConfig {
  std::filesystem::path socket{"/run/cubreach/cubreachd.sock"};
  std::string group{};  ///< besides the daemon's user and root, members of this group may connect
  int max_clients{8};
  double idle_timeout_s{60.0};    ///< a connection silent this long is closed
  double request_timeout_s{5.0};  ///< a request line begun must end within this
};

/// The per-cycle recorder (`cubreach ctl record start|stop`, docs/daemon.md "Recording").
struct RecordingConfig {
  /// `record start` without a folder records into a new folder here, named by the UTC time.
  std::filesystem::path dir{"/var/lib/cubreach/recordings"};
  int every_n_cycles{1};  ///< one row per this many cycles
};

/// `cameras.backend` for the robot backend's own cameras.
inline constexpr std::string_view kRobotCameras = "robot";

/// The vision thread (docs/daemon.md "Tracking and reaching"). Off while `colors` is empty.
struct VisionConfig {
  /// The colour database (vision::ColorDatabase file, e.g. a demo run's colors.yaml).
  std::filesystem::path colors{};
  /// Object 0 is the ball, objects 1 … 5 the hand's markers in the model's marker order.
  std::vector<vision::ObjectConfig> objects{};
  vision::FitMethod method{vision::FitMethod::kEdfe};
  /// Search windows around the controller's predictions (else every frame is searched whole).
  bool search_windows{true};
  double window_half_size_px{40.0};
  /// The camera's Grab waits at most this long before it is asked again [s].
  double grab_timeout_s{0.2};
};

/// The forward model the controller uses, and what `babble` and `train` make it from.
struct ModelConfig {
  /// The model bundle (`cubreach demo`'s model.json, control::SaveForwardModel): loaded at
  /// start when it exists, and where `train` saves (atomically). Empty = none.
  std::filesystem::path file{};
  /// The babbling dataset `babble` appends to (resumed when it exists) and `train` trains
  /// on. Empty = no babbling.
  std::filesystem::path dataset{};
  demo::TrainingSettings training{};
  /// While reaching, every frame's markers update the model's consequents by RLS
  /// (control::ForwardModelAdapter, the demo's online adaptation), primed with the dataset.
  /// model.file keeps the model as trained.
  bool adapt_online{true};
  /// Where the adapted model is kept (the trained bundle with the adapted networks, written
  /// atomically): at most every 10 s while it adapts, and when the daemon stops. Loaded at
  /// start instead of `file` when it exists; `train` removes it (the new model starts as
  /// trained). Empty = the adapted model lives in memory only.
  std::filesystem::path adapted_file{};
  /// `train` adds, at every pose where a marker was seen by neither eye, that marker as
  /// located from the others (control::AddLocatedMarkers): the palm, turned away from the
  /// eyes while babbling, is otherwise never learnt. The dataset file is not changed.
  bool locate_unseen_markers{true};
};

/// What TRACKING and REACHING do besides the controller's own settings.
struct ActivityConfig {
  /// A reach that has not finished after this long ends as failed [s].
  double reach_timeout_s{30.0};
  /// A reach first sends the arm to the centre of the servo's box (where the model was
  /// babbled) and servoes from there; false: from where the arm is.
  bool servo_from_box_centre{true};
  /// `reach` (the ball) first rolls the servo out on the model (control/servo/reach_prediction.h)
  /// and refuses, with the reason, a ball the model knows no posture for.
  bool predict_reach{true};
  /// ... when the rollout stalls this far short of the ball's target [px].
  double unreachable_px{10.0};
  /// `reach pose FILE` reads FILE only beneath this folder (a name relative to it, or an
  /// absolute path inside it), a regular file of at most kMaxPoseFileBytes, no link followed:
  /// a request never makes the daemon read anything else (docs/daemon.md, the socket's rules).
  std::filesystem::path targets_dir{"/var/lib/cubreach/targets"};
};

struct DaemonConfig {
  rt::LoopConfig loop{};
  rt::RtConfig realtime{};
  log::LoggingConfig logging{};
  hal::BackendSelection robot{"fake", {}, {}};
  ControlConfig control{};
  cubreach::control::FaultMonitorConfig safety{};  // qualified: `control` is a member too
  /// Every position set-point the daemon writes, for every joint group.
  cubreach::control::SetpointLimiterConfig limits{};
  RecordingConfig recording{};
  /// The stereo cameras: `robot` (the robot backend's own, e.g. the simulator's) or a camera
  /// backend (`shm`, …).
  hal::BackendSelection cameras{std::string(kRobotCameras), {}, {}};
  VisionConfig vision{};
  ModelConfig model{};
  /// The tracking and reaching controller (control::ControllerConfig); the head pose, held
  /// wrist yaw and marker positions are taken from the model when one is loaded.
  cubreach::control::ControllerConfig controller{};
  ActivityConfig activities{};
  /// `babble`: the safe box, settling and capture (control::BabblingConfig; num_poses is the
  /// default of `babble` without a count).
  cubreach::control::BabblingConfig babbling{};
  /// ROS 2 over DDS: the topics published (docs/dds.md). Off by default.
  cubreach::dds::DdsConfig dds{};
};

/// Loads `file` and checks the selected backends' options, and what the daemon checks when it
/// starts without the robot at hand (ValidateDaemonConfig), so that `config check` passing
/// means cubreachd starts. Throws config::ConfigError.
DaemonConfig LoadDaemonConfig(const std::filesystem::path& file);

/// The checks across keys that a schema of one key cannot make: cubreachd moves the right arm
/// only (`controller.arm_side: left` is refused, so that a config naming one arm never moves
/// the other); fixed_head_deg, torso_deg and the arm box inside the iCub's joint ranges; the
/// box's two corners of six values, min below max; five hand markers or none; a socket path
/// that fits a Unix socket's address; a `control.group` that exists; marker colours that can
/// name their DDS topics when `dds` publishes markers. Throws
/// config::ConfigError located in `file`.
void ValidateDaemonConfig(const std::filesystem::path& file, const DaemonConfig& config);

/// `message` about `key` ("vision.objects[2].color"), located where `file` writes it (line 0
/// when it does not: a default).
config::ConfigError ConfigErrorAt(const std::filesystem::path& file, const std::string& key,
                                  const std::string& message);

/// The hand markers' names: the colours of objects 1 … 5, in the model's marker order; none
/// unless `vision` has the six objects.
std::vector<std::string> MarkerNames(const VisionConfig& vision);

/// The effective configuration, backends' options included, as YAML.
std::string EffectiveConfig(const DaemonConfig& config);

/// `cubreach config defaults --backend NAME`: every option of the robot or camera backend
/// `name` with its default and meaning (`robot`, the cameras of the robot backend, has none).
/// Throws std::invalid_argument naming the known backends for an unknown name.
std::string DocumentBackendOptions(std::string_view name);

/// Registers every backend linked into the applications.
void RegisterBackends();

}  // namespace cubreach::app

namespace cubreach::config {
template <>
struct Schema<app::ControlConfig> {
  static void Describe(Fields<app::ControlConfig>* f);
};
template <>
struct Schema<app::RecordingConfig> {
  static void Describe(Fields<app::RecordingConfig>* f);
};
template <>
struct Schema<app::VisionConfig> {
  static void Describe(Fields<app::VisionConfig>* f);
};
template <>
struct Schema<app::ModelConfig> {
  static void Describe(Fields<app::ModelConfig>* f);
};
template <>
struct Schema<app::ActivityConfig> {
  static void Describe(Fields<app::ActivityConfig>* f);
};
template <>
struct Schema<app::DaemonConfig> {
  static void Describe(Fields<app::DaemonConfig>* f);
};
}  // namespace cubreach::config
