#include "apps/common/demo_config.h"

#include <filesystem>

namespace cubreach::demo {

control::TrainForwardOptions TrainOptionsFrom(const TrainingSettings& settings) {
  control::TrainForwardOptions options;
  options.radius = settings.radius;
  options.epochs = settings.epochs;
  options.check_fraction = settings.check_fraction;
  options.max_rules = settings.max_rules;
  options.seed = settings.seed;
  return options;
}

}  // namespace cubreach::demo

namespace cubreach::config {

void Schema<demo::TrainingSettings>::Describe(Fields<demo::TrainingSettings>* f) {
  using C = demo::TrainingSettings;
  f->Add("radius", &C::radius, "Subtractive clustering radius (unit hyperbox)", Range{0.01, 2.0});
  f->Add("epochs", &C::epochs, "Hybrid-rule training epochs", Range{0, 10000});
  f->Add("check_fraction", &C::check_fraction, "Fraction of the poses held out", Range{0.0, 0.9});
  f->Add("max_rules", &C::max_rules, "At most this many rules per network (0 = no bound)",
         Range{0, 10000});
  f->Add("seed", &C::seed, "Seed of the held-out split");
}

void Schema<demo::StageSizes>::Describe(Fields<demo::StageSizes>* f) {
  using C = demo::StageSizes;
  f->Add("babble_poses", &C::babble_poses, "Babbling poses", Range{10, 100000});
  f->Add("training", &C::training, "Forward model training");
}

void Schema<demo::DemoConfig>::Describe(Fields<demo::DemoConfig>* f) {
  using C = demo::DemoConfig;
  f->Add("scenario", &C::scenario, "Scenario file; empty = the built-in default");
  f->Add("control_period_s", &C::control_period_s, "Controller cycle of the lock-step run [s]",
         Range{0.0005, 0.05});
  f->Add("vision_latency_s", &C::vision_latency_s,
         "Delay from a frame's capture to its detections reaching the controller [s]",
         Range{0.0, 0.5});
  f->Add("search_windows", &C::search_windows,
         "Restrict vision to windows around the controller's predictions");
  f->Add("colour_postures_deg", &C::colour_postures_deg,
         "Arm postures (board order) whose rendered views the colours are learnt from [deg]",
         NonEmpty{});
  f->Add("colour_mask_shrink", &C::colour_mask_shrink,
         "Ground-truth outlines are shrunk by this factor for colour learning", Range{0.1, 1.0});
  f->Add("babbling", &C::babbling, "Babbling engine settings (control::BabblingConfig)");
  f->Add("full", &C::full, "Sizes of the full demo");
  f->Add("tile_sizes", &C::tile_sizes, "Sizes of each workspace tile after the first (full demo)");
  f->Add("tile_shifts_deg", &C::tile_shifts_deg,
         "Workspace tiles: the babbling box shifted by these angles (six model joints) [deg], "
         "each learnt by a model of its own; --quick learns the first only",
         NonEmpty{});
  f->Add("arms", &C::arms,
         "The arms that learn and reach (right, left), each over every tile; the left arm's "
         "tiles are the right's mirrored",
         NonEmpty{});
  f->Add("quick", &C::quick, "Sizes of `cubreach demo --quick`");
  f->Add("controller", &C::controller, "The real-time controller");
  f->Add("home_deg", &C::home_deg, "Where the arm waits while the head looks (board order) [deg]");
  f->Add("servo_from_box_centre", &C::servo_from_box_centre,
         "The servo starts at the centre of the babbling box (false: from home)");
  f->Add("reachable_pinned_deg", &C::reachable_pinned_deg,
         "Random balls: a joint of the exact-kinematics solution this close to the servo's limit "
         "margin is pinned; more than three pinned, not reachable [deg]",
         Range{0.0, 20.0});
  f->Add("targets", &C::targets,
         "Reaches of the full demo: the scenario's ball, then random positions any tile reaches "
         "(--quick: 1)",
         Range{1, 10000});
  f->Add("seed", &C::seed, "Seed of the random ball positions");
  f->Add("track_timeout_s", &C::track_timeout_s, "Give up looking for the ball after [s]",
         Range{0.1, 600.0});
  f->Add("reach_timeout_s", &C::reach_timeout_s, "Give up a reach after [s]", Range{0.1, 600.0});
  f->Add("reach_attempts", &C::reach_attempts,
         "Servo attempts per reach (a stalled servo starts again from its start)", Range{1, 10});
  f->Add("success_distance_m", &C::success_distance_m,
         "A converged reach succeeds when the palm marker is this close to its pre-grasp point "
         "(ground truth) [m]",
         Range{0.0001, 1.0});
  f->Validate([](const C& c) -> std::optional<Problem> {
    if (!c.scenario.empty() && !std::filesystem::exists(c.scenario)) {
      return Problem{"scenario", "no scenario file '" + c.scenario + "'"};
    }
    return std::nullopt;
  });
}

}  // namespace cubreach::config
