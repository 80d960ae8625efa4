// cubreach: the command line. Verbs are added by the files named in verbs.h.

#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/verbs.h"
#include "core/config_schema.h"

int main(int argc, char** argv) {
  CLI::App app{"cubreach: vision-guided reaching for the iCub arm (babbling, ANFIS forward "
               "model, visual servoing)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "cubreach 0.1.0");

  cubreach::app::RegisterBackends();
  cubreach::cli::AddConfigVerbs(&app);
  cubreach::cli::AddDemoVerb(&app);
  cubreach::cli::AddAnfisVerbs(&app);
  cubreach::cli::AddVisionVerbs(&app);
  cubreach::cli::AddSimVerbs(&app);
  cubreach::cli::AddCtlVerb(&app);
  cubreach::cli::AddCanVerbs(&app);
  cubreach::cli::AddReportVerb(&app);
  cubreach::cli::AddCameraVerbs(&app);
  cubreach::cli::AddCalibrateVerbs(&app);
  cubreach::cli::AddBringupVerbs(&app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const cubreach::cli::ExitError& e) {
    if (!e.message.empty()) fmt::print(stderr, "cubreach: {}\n", e.message);
    return e.code;
  } catch (const cubreach::config::ConfigError& e) {
    fmt::print(stderr, "cubreach: configuration error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "cubreach: {}\n", e.what());
    return 1;
  }
  return 0;
}
