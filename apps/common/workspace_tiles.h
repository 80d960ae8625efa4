#pragma once

/// @file
/// The demo's workspace as tiles. One ANFIS forward model learns a box of ±10–13° per joint to
/// a fraction of a pixel; over a box twice as wide the same recipe is 3–5 px off (issue 18's
/// measurements), because each rule's linear consequent must then cover twice the curvature. So
/// the arm's workspace is covered by several boxes — the babbling box shifted — each babbled at
/// a head posture that looks at its own centre, and learnt by a model of its own (four ANFIS
/// networks, as D3.5's). A ball is reached with the tile whose model's rollout reaches it most
/// centrally in its box (control/servo/reach_prediction.h, ChooseTile).

#include <array>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <optional>

#include <Eigen/Core>

#include "apps/common/demo_config.h"
#include "apps/common/reach_session.h"
#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "sim/scenario.h"

namespace cubreach::demo {

/// The demo's controller config for `arm` babbling `babbling`'s box at the scenario's head
/// (mirrored for the left arm): the box, the fixed head and wrist yaw, the ball's and markers'
/// objects and sizes, the markers' layout (mirrored for the left hand) and the approach to the
/// ball (mirrored for the left arm), and the workspace guard's table, all from the scenario and
/// the babbling config.
control::ControllerConfig DemoControllerConfig(const DemoConfig& config,
                                               const sim::Scenario& scenario,
                                               const control::BabblingConfig& babbling,
                                               kinematics::Side arm = kinematics::Side::kRight);

struct WorkspaceTile {
  std::string name;  ///< "base", then "tile-1", …; the left arm's "left-base", "left-tile-1", …
  kinematics::Side arm{kinematics::Side::kRight};
  std::array<double, 6> shift_deg{};     ///< of the babbling box
  control::BabblingConfig babbling;      ///< its box, at its head
  control::ControllerConfig controller;  ///< its box and fixed head (the model's view)
  std::array<double, 7> servo_start{};   ///< the box centre at the wrist yaw [rad]
};

/// The tiles of config.tile_shifts_deg (the first `count` of them; all when count < 0) for each
/// of config.arms, arm by arm. A tile's head looks at the hand at its box's centre
/// (HeadLookingAtHand), except the base tile (no shift) which keeps the scenario's head
/// (mirrored for the left arm). A tile whose box leaves the arm's joint limits
/// throws config::ConfigError at `config_file`'s line of that tile (std::invalid_argument when
/// the config came from no file).
std::vector<WorkspaceTile> MakeWorkspaceTiles(const DemoConfig& config,
                                              const sim::Scenario& scenario, int count = -1,
                                              const std::filesystem::path& config_file = {});

/// Which tile reaches a ball.
struct TileChoice {
  int tile{-1};  ///< index into the tiles; -1: no tile's model reaches the ball
  /// Every tile whose model reaches it, best first (`tile` is the first): the next to try when
  /// a tile's servo stalls.
  std::vector<int> ranked;
  /// Each tile's rollout (none: the tile has no model).
  std::vector<std::optional<control::ReachPrediction>> predictions;
  /// When no tile reaches it: each tile's reason ("base: stalls 12.3 px short …; tile-1: …").
  std::string refused;
};

/// Rolls the servo out on each tile's model (its rig's controller: model, box, fixed eyes) from
/// the tile's servo start towards the ball at `p_RootBall`, and chooses, of the tiles whose
/// rollout reaches it (converged before stalled within the tolerance), the one whose final
/// posture lies farthest inside its box (the smallest distance to a face, as a fraction of the
/// joint's range), and ranks the others so. `rigs[t]` is tile t's rig. The
/// lock-step rigs run on this thread, so their models are free between steps.
TileChoice ChooseTile(const std::vector<LockStepRig*>& rigs,
                      const std::vector<WorkspaceTile>& tiles, const Eigen::Vector3d& p_RootBall,
                      const control::ReachPredictionOptions& options = {});

/// The index of each arm's first tile, in the tiles' order (one per arm).
std::vector<std::size_t> FirstTileOfEachArm(const std::vector<WorkspaceTile>& tiles);

/// The arms share the eyes and the markers' colours, so every arm waits at `home` (board order
/// [rad]; the same joint angles are the left arm's mirror image) out of the views before either
/// babbles a tile or the eyes look for the ball. Each arm is moved by its first tile's rig
/// (`rigs[t]` is tile t's).
void AllArmsHome(const std::vector<LockStepRig*>& rigs, const std::vector<WorkspaceTile>& tiles,
                 const std::array<double, 7>& home, double timeout_s);

/// Looks for the ball from each arm's first tile's head in turn (the right arm's looks at the
/// table's right half, the left's at its left), every arm home, until one centres it.
/// Returns that tile's index and its track; when none centred it in time, the first look's that
/// triangulated it at all (the first tile's, not known, when none did).
std::pair<int, BallTrack> TrackFromEachArm(const std::vector<LockStepRig*>& rigs,
                                           const std::vector<WorkspaceTile>& tiles,
                                           const std::array<double, 7>& home,
                                           const ReachOptions& options);

}  // namespace cubreach::demo
