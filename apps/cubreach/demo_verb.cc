// `cubreach demo`: the main job. Until the reach issue lands it says what is missing.

#include <fmt/format.h>

#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

void AddDemoVerb(CLI::App* app) {
  CLI::App* demo = app->add_subcommand(
      "demo", "Simulated robot babbles, learns its forward model, reaches the ball, writes a report");
  demo->callback([] {
    throw ExitError{3,
                    "the demo is not built yet: it needs the simulator (sim/), the ANFIS forward "
                    "model (control/anfis) and the vision pipeline (vision/)"};
  });
}

}  // namespace cubreach::cli
