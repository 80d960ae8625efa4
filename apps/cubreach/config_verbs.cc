// `cubreach config check FILE` and `cubreach config defaults [--backend NAME]`.

#include <fmt/format.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

void AddConfigVerbs(CLI::App* app) {
  CLI::App* config = app->add_subcommand("config", "Check configuration files and show defaults");
  config->require_subcommand(1);

  auto file = std::make_shared<std::string>();
  CLI::App* check = config->add_subcommand(
      "check", "Validate a daemon config file and print the effective configuration");
  check->add_option("FILE", *file, "Config file (YAML)")->required();
  check->callback([file] {
    const app::DaemonConfig loaded = app::LoadDaemonConfig(*file);
    fmt::print("# {}: valid\n{}\n", *file, app::EffectiveConfig(loaded));
  });

  auto backend = std::make_shared<std::string>();
  CLI::App* defaults = config->add_subcommand(
      "defaults", "Print every key of the daemon config with its default and meaning");
  defaults->add_option("--backend", *backend,
                       "Instead, every option of this robot or camera backend (robot.options, "
                       "cameras.options)");
  defaults->callback([backend] {
    if (backend->empty()) {
      fmt::print("{}", config::DocumentDefaults<app::DaemonConfig>());
      return;
    }
    try {
      fmt::print("{}", app::DocumentBackendOptions(*backend));
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError("--backend", e.what());
    }
  });
}

}  // namespace cubreach::cli
