#pragma once

/// @file
/// The configuration of `cubreach demo` (config/demo.yaml): the scenario, the lock-step rig,
/// colour learning, babbling and training sizes (full and --quick), the controller, and the
/// reaches. Loaded with config::Schema, so every error names file, line, column and key.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "control/controller.h"
#include "control/forward_model.h"
#include "core/config_schema.h"

namespace cubreach::demo {

/// The forward model's training recipe (control::TrainForwardOptions' tunable part).
struct TrainingSettings {
  double radius{0.3};         ///< subtractive clustering radius (unit hyperbox)
  int epochs{20};             ///< hybrid-rule epochs
  double check_fraction{0.2};  ///< poses held out
  int max_rules{60};
  std::uint64_t seed{1};
};

/// The recipe as the trainer's options (the rest at their defaults).
control::TrainForwardOptions TrainOptionsFrom(const TrainingSettings& settings);

/// The sizes that --quick replaces.
struct StageSizes {
  int babble_poses{1200};
  TrainingSettings training{};
};

struct DemoConfig {
  /// Scenario file; empty = the built-in default (that of config/scenarios/default.yaml).
  std::string scenario{};
  double control_period_s{0.002};  ///< controller cycle in the lock-step run [s]
  double vision_latency_s{0.03};   ///< capture → detections delivered to the controller [s]
  bool search_windows{false};      ///< restrict vision to windows around the predictions
  /// Arm postures (board order [deg]) whose rendered views the colours are learnt from.
  // In the babbling box the palm faces the table and the back the eyes; turned by the wrist's
  // pronosupination the palm shows. Views of both, so that every marker is seen.
  std::vector<std::array<double, 7>> colour_postures_deg{
      {-23.0, 47.0, 43.0, 80.0, 28.0, -25.0, 5.0},
      {-23.0, 47.0, 43.0, 60.0, 28.0, -25.0, 5.0},
      {-23.0, 47.0, 43.0, 80.0, -10.0, -25.0, 5.0},
      {-23.0, 47.0, 43.0, 80.0, -45.0, -25.0, 5.0}};
  double colour_mask_shrink{0.7};  ///< of the true outlines, to leave out edge pixels
  /// The babbling engine's settings (control::BabblingConfig; babbling.num_poses is set from
  /// full/quick below).
  config::Section babbling{};
  StageSizes full{};
  /// The workspace as tiles (apps/common/workspace_tiles.h): each the babbling box shifted by
  /// these angles (the six model joints, board order [deg]), babbled and learnt by a model of its
  /// own. The full demo learns every tile; --quick only the first.
  // Proposed by bench/reach/workspace_coverage --plan: the base box reaches 9 of the 110 table
  // cells (2 cm) the arm reaches over its whole range; with these four, 44.
  std::vector<std::array<double, 6>> tile_shifts_deg{{0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
                                                     {-13.0, -18.0, 11.0, -8.0, -4.0, 14.0},
                                                     {-15.0, 23.0, 46.0, 15.0, -2.0, -29.0},
                                                     {-24.0, -21.0, 6.0, -32.0, -5.0, 14.0},
                                                     {-3.0, -9.0, 12.0, 12.0, -4.0, 14.0}};
  // 500 poses with the trainer's own recipe (radius 0.85, 40 epochs) reach the scenario's ball in
  // about 60 s; 250 with 8 epochs (held-out 2.1 px) stopped 12 mm short. 400 were enough until
  // the workspace guard skipped the 8 of them closest to the table, the reach's own region:
  // then the reach needed two attempts, and a rerun failed 12 mm short.
  StageSizes quick{500, {0.85, 40, 0.2, 60, 1}};
  /// Each workspace tile after the first, in the full demo: the quick recipe, which learns a
  /// box to ~0.7 px from 500 poses.
  StageSizes tile_sizes{500, {0.85, 40, 0.2, 60, 1}};
  /// The arms that learn and reach, each over every tile: the left arm's tiles are the right's
  /// mirrored (the same joint angles, the head mirrored: kinematics::MirroredHead), named
  /// "left-base", "left-tile-1", …. `cubreach demo --arm` keeps one.
  std::vector<kinematics::Side> arms{kinematics::Side::kRight, kinematics::Side::kLeft};
  control::ControllerConfig controller{};
  /// Where the arm waits while the head looks for the ball (board order [deg]).
  std::array<double, 7> home_deg{-50.0, 35.0, 30.0, 70.0, -10.0, -20.0, 0.0};
  /// Once the ball is triangulated the arm goes to the centre of the babbling box, where the
  /// model was trained, and the servo starts there (false: from home, outside the box).
  bool servo_from_box_centre{true};
  /// Random balls: a joint of the exact-kinematics solution this close to the servo's limit
  /// margin is pinned; more than three pinned, not reachable (demo::ReachableOptions) [deg].
  double reachable_pinned_deg{1.0};
  /// Reaches of the full demo: the first at the scenario's ball, then random positions any
  /// tile reaches; --quick reaches the scenario's ball only (unless --targets).
  int targets{5};
  std::uint64_t seed{1};  ///< of the random ball positions
  double track_timeout_s{8.0};
  double reach_timeout_s{25.0};
  /// A servo stopped out of reach or without progress starts again from its start, the
  /// model adapted meanwhile: attempts in all (demo::ReachOptions::attempts).
  int reach_attempts{2};
  double success_distance_m{0.01};
};

}  // namespace cubreach::demo

namespace cubreach::config {
template <>
struct Schema<demo::TrainingSettings> {
  static void Describe(Fields<demo::TrainingSettings>* f);
};
template <>
struct Schema<demo::StageSizes> {
  static void Describe(Fields<demo::StageSizes>* f);
};
template <>
struct Schema<demo::DemoConfig> {
  static void Describe(Fields<demo::DemoConfig>* f);
};
}  // namespace cubreach::config
