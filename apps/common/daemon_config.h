#pragma once

/// @file
/// The configuration file of cubreachd (and of `cubreach config check`): one typed schema for
/// every section; defaults live in the structs' initialisers and are printed by
/// `cubreach config defaults`.

#include <filesystem>

#include "control/safety/fault_monitor.h"
#include "control/safety/setpoint_limiter.h"
#include "core/config_schema.h"
#include "core/log.h"
#include "hal/backend_registry.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"

namespace cubreach::app {

/// The control socket (the socket file is created with mode 0660).
struct ControlConfig {
  std::filesystem::path socket{"/run/cubreach/cubreachd.sock"};
  std::string group{};  ///< besides the daemon's user and root, members of this group may connect
  int max_clients{8};
};

/// The per-cycle recorder (`cubreach ctl record start|stop`, docs/daemon.md "Recording").
struct RecordingConfig {
  /// `record start` without a folder records into a new folder here, named by the UTC time.
  std::filesystem::path dir{"/var/lib/cubreach/recordings"};
  int every_n_cycles{1};  ///< one row per this many cycles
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
};

/// Loads `file` and checks the selected backends' options too. Throws config::ConfigError.
DaemonConfig LoadDaemonConfig(const std::filesystem::path& file);

/// The effective configuration, backends' options included, as YAML.
std::string EffectiveConfig(const DaemonConfig& config);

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
struct Schema<app::DaemonConfig> {
  static void Describe(Fields<app::DaemonConfig>* f);
};
}  // namespace cubreach::config
