#include "apps/common/daemon_config.h"

#include "drivers/icub_can/can_backend.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "hal/fake/fake_robot.h"
#include "sim/sim_robot.h"

namespace cubreach::app {

DaemonConfig LoadDaemonConfig(const std::filesystem::path& file) {
  DaemonConfig config = config::LoadFile<DaemonConfig>(file);
  hal::Robots().Check(config.robot);
  return config;
}

std::string EffectiveConfig(const DaemonConfig& config) {
  YAML::Node root = config::Codec<DaemonConfig>::Dump(config);
  root["robot"]["options"] = YAML::Load(hal::Robots().Check(config.robot));
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

void RegisterBackends() {
  static const bool once = [] {
    hal::fake::RegisterBackend();
    sim::RegisterBackend();
    icub_can::RegisterBackends();  // can, replay
    shm_camera::RegisterBackend();  // the shm camera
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
  f->Add("max_clients", &C::max_clients, "Connections served at once", Range{1, 64});
}

void Schema<app::RecordingConfig>::Describe(Fields<app::RecordingConfig>* f) {
  using R = app::RecordingConfig;
  f->Add("dir", &R::dir,
         "Folder under which `record start` (without a folder) makes one per recording, named "
         "by the UTC time",
         NonEmpty{});
  f->Add("every_n_cycles", &R::every_n_cycles, "Record one cycle in this many", Range{1, 1000000});
}

void Schema<app::DaemonConfig>::Describe(Fields<app::DaemonConfig>* f) {
  f->Add("loop", &app::DaemonConfig::loop, "The fixed-rate control loop");
  f->Add("realtime", &app::DaemonConfig::realtime, "Real-time set-up of the loop thread");
  f->Add("logging", &app::DaemonConfig::logging, "Log level and sinks");
  f->Add("robot", &app::DaemonConfig::robot, "Which robot backend drives the joints");
  f->Add("control", &app::DaemonConfig::control, "The control socket");
  f->Add("safety", &app::DaemonConfig::safety,
         "The fault monitor: what faults the daemon and what the arm does then");
  f->Add("limits", &app::DaemonConfig::limits,
         "Set-point limits of every joint group (inside the robot's own joint and speed limits)");
  f->Add("recording", &app::DaemonConfig::recording, "The per-cycle recorder");
}
}  // namespace cubreach::config
