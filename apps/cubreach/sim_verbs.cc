// `cubreach sim ...`: replaced by the sim module's verbs when it lands.

#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

void AddSimVerbs(CLI::App* app) {
  CLI::App* verb = app->add_subcommand("sim", "(not built yet)");
  verb->callback([] { throw ExitError{3, "the sim module is not built yet"}; });
}

}  // namespace cubreach::cli
