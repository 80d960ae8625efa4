// `cubreach vision ...`: replaced by the vision module's verbs when it lands.

#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

void AddVisionVerbs(CLI::App* app) {
  CLI::App* verb = app->add_subcommand("vision", "(not built yet)");
  verb->callback([] { throw ExitError{3, "the vision module is not built yet"}; });
}

}  // namespace cubreach::cli
