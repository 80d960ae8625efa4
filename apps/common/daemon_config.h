#pragma once

/// @file
/// The configuration file of cubreachd (and of `cubreach config check`): one typed schema for
/// every section; defaults live in the structs' initialisers and are printed by
/// `cubreach config defaults`.

#include <filesystem>

#include "core/config_schema.h"
#include "core/log.h"
#include "hal/backend_registry.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"

namespace cubreach::app {

struct DaemonConfig {
  rt::LoopConfig loop{};
  rt::RtConfig realtime{};
  log::LoggingConfig logging{};
  hal::BackendSelection robot{"fake", {}, {}};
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
struct Schema<app::DaemonConfig> {
  static void Describe(Fields<app::DaemonConfig>* f);
};
}  // namespace cubreach::config
