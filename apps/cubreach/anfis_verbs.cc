// `cubreach anfis ...`: replaced by the anfis module's verbs when it lands.

#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

void AddAnfisVerbs(CLI::App* app) {
  CLI::App* verb = app->add_subcommand("anfis", "(not built yet)");
  verb->callback([] { throw ExitError{3, "the anfis module is not built yet"}; });
}

}  // namespace cubreach::cli
