#include "apps/common/workspace_tiles.h"

#include <algorithm>
#include <numbers>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "apps/common/daemon_config.h"
#include "apps/common/reach_session.h"
#include "kinematics/icub.h"

namespace cubreach::demo {

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;

struct JointRange {
  control::JointVector lo;
  control::JointVector hi;
};

// The smallest distance of `q` to its box's faces, as a fraction of that joint's range.
double InteriorMargin(const control::JointVector& q, const JointRange& box) {
  return ((q - box.lo).cwiseMin(box.hi - q).array() / (box.hi - box.lo).array()).minCoeff();
}
}  // namespace

control::ControllerConfig DemoControllerConfig(const DemoConfig& config,
                                               const sim::Scenario& scenario,
                                               const control::BabblingConfig& babbling,
                                               kinematics::Side arm) {
  control::ControllerConfig c = config.controller;
  c.arm_side = arm;
  // One set-up for the model and the servo: the head pose the scenario babbles with (its
  // mirror image for the left arm), the babbling's wrist yaw and joint box.
  std::array<double, 6> head = scenario.robot.head_deg;
  if (arm == kinematics::Side::kLeft) head = kinematics::MirroredHead(head);
  for (std::size_t i = 0; i < 6; ++i) c.fixed_head_deg[i] = head[i];
  c.fixed_wrist_yaw_deg = babbling.wrist_yaw_deg;
  c.arm_box_min_deg.assign(babbling.box_min_deg.begin(), babbling.box_min_deg.end());
  c.arm_box_max_deg.assign(babbling.box_max_deg.begin(), babbling.box_max_deg.end());
  c.ball_object = kBallObject;
  c.marker_objects = {1, 2, 3, 4, 5};
  c.ball_target.ball_radius_m = scenario.ball.radius;
  c.ball_target.marker_radius_m = scenario.robot.markers.at(0).radius;
  c.hand_markers_m = HandMarkerPositions(scenario, arm);
  // The left hand comes to the ball from the left: the approach direction mirrored.
  if (arm == kinematics::Side::kLeft) c.ball_target.approach_world[1] *= -1.0;
  // The workspace guard knows the scenario's table, as a robot's config knows its own.
  c.workspace_guard.table = scenario.table.enabled;
  c.workspace_guard.table_top_centre_m = scenario.table.top_centre;
  c.workspace_guard.table_top_size_m = scenario.table.top_size;
  return c;
}

std::vector<WorkspaceTile> MakeWorkspaceTiles(const DemoConfig& config,
                                              const sim::Scenario& scenario, int count,
                                              const std::filesystem::path& config_file) {
  const control::BabblingConfig base =
      config::LoadSection<control::BabblingConfig>(config.babbling);
  const std::size_t n = count < 0 ? config.tile_shifts_deg.size()
                                  : std::min<std::size_t>(static_cast<std::size_t>(count),
                                                          config.tile_shifts_deg.size());
  std::vector<WorkspaceTile> tiles;
  for (const kinematics::Side arm : config.arms) {
    const auto joints = kinematics::ArmBoardJoints(
        arm, kinematics::ParseHardwareVersion(scenario.robot.arm_version));
    for (std::size_t t = 0; t < n; ++t) {
      WorkspaceTile tile;
      tile.arm = arm;
      tile.shift_deg = config.tile_shifts_deg[t];
      const bool shifted = std::any_of(tile.shift_deg.begin(), tile.shift_deg.end(),
                                       [](double d) { return d != 0.0; });
      tile.name = t == 0 && !shifted ? std::string("base") : fmt::format("tile-{}", t);
      if (arm == kinematics::Side::kLeft) tile.name = "left-" + tile.name;
      tile.babbling = base;
      tile.babbling.marker_objects = {1, 2, 3, 4, 5};
      for (std::size_t j = 0; j < 6; ++j) {
        tile.babbling.box_min_deg[j] += tile.shift_deg[j];
        tile.babbling.box_max_deg[j] += tile.shift_deg[j];
        const double lo = joints[j].min_position / kDegToRad,
                     hi = joints[j].max_position / kDegToRad;
        if (tile.babbling.box_min_deg[j] < lo || tile.babbling.box_max_deg[j] > hi) {
          const std::string key = fmt::format("tile_shifts_deg[{}]", t);
          const std::string message = fmt::format(
              "the shifted box of joint {} ({:.1f} … {:.1f} deg) leaves its limits ({:.1f} … "
              "{:.1f} deg)",
              j, tile.babbling.box_min_deg[j], tile.babbling.box_max_deg[j], lo, hi);
          if (!config_file.empty()) throw app::ConfigErrorAt(config_file, key, message);
          throw std::invalid_argument(key + ": " + message);
        }
      }
      tile.servo_start = BabblingBoxCentre(tile.babbling);
      tile.controller = DemoControllerConfig(config, scenario, tile.babbling, arm);
      if (shifted) {
        const std::array<double, 6> head = HeadLookingAtHand(
            scenario, tile.controller, tile.servo_start, tile.controller.fixed_head_deg);
        for (std::size_t j = 0; j < 6; ++j) tile.controller.fixed_head_deg[j] = head[j];
      }
      tiles.push_back(std::move(tile));
    }
  }
  return tiles;
}

TileChoice ChooseTile(const std::vector<LockStepRig*>& rigs,
                      const std::vector<WorkspaceTile>& tiles, const Eigen::Vector3d& p_RootBall,
                      const control::ReachPredictionOptions& options) {
  if (rigs.size() != tiles.size()) throw std::invalid_argument("ChooseTile: one rig per tile");
  TileChoice choice;
  struct Candidate {
    int tile;
    bool converged;
    double margin;
  };
  std::vector<Candidate> candidates;
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    control::Controller& c = rigs[t]->controller();
    std::optional<control::ReachPrediction> p;
    if (c.model() != nullptr) {
      p = control::PredictBallReach(
          c.model(), c.config().servo, c.arm_box_min(), c.arm_box_max(),
          Eigen::Map<const control::JointVector>(tiles[t].servo_start.data()), c.fixed_rig(),
          p_RootBall, rigs[t]->simulation().kinematics().X_RootWorld().linear(),
          c.config().ball_target, options);
    }
    if (p && p->reachable) {
      candidates.push_back({static_cast<int>(t), p->status == control::ServoStatus::kConverged,
                            InteriorMargin(p->q_final, {c.arm_box_min(), c.arm_box_max()})});
    }
    choice.predictions.push_back(p);
  }
  // A learnt model is weakest at its box's edges (its held-out largest errors are there), so
  // the tile that holds the ball's posture most centrally reaches it most surely. On the full
  // demo's five balls the least joint motion chose two tiles whose servo then stalled 1.8 and
  // 3.6 px short; the oracle reached both in another tile.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) {
                     if (a.converged != b.converged) return a.converged;
                     return a.margin > b.margin;
                   });
  for (const Candidate& c : candidates) choice.ranked.push_back(c.tile);
  if (!choice.ranked.empty()) choice.tile = choice.ranked.front();
  if (choice.tile < 0) {
    for (std::size_t t = 0; t < tiles.size(); ++t) {
      const auto names = rigs[t]->robot().joint_group(ArmGroup(tiles[t].arm))->joint_names();
      if (!choice.refused.empty()) choice.refused += "; ";
      choice.refused += tiles[t].name + ": ";
      choice.refused += choice.predictions[t]
                            ? control::DescribeReachPrediction(*choice.predictions[t],
                                                               {names.begin(), names.end()})
                            : std::string("no model");
    }
  }
  return choice;
}

std::vector<std::size_t> FirstTileOfEachArm(const std::vector<WorkspaceTile>& tiles) {
  std::vector<std::size_t> first;
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    if (std::none_of(first.begin(), first.end(),
                     [&](std::size_t f) { return tiles[f].arm == tiles[t].arm; }))
      first.push_back(t);
  }
  return first;
}

void AllArmsHome(const std::vector<LockStepRig*>& rigs, const std::vector<WorkspaceTile>& tiles,
                 const std::array<double, 7>& home, double timeout_s) {
  for (const std::size_t t : FirstTileOfEachArm(tiles)) GoHome(*rigs[t], home, timeout_s);
}

std::pair<int, BallTrack> TrackFromEachArm(const std::vector<LockStepRig*>& rigs,
                                           const std::vector<WorkspaceTile>& tiles,
                                           const std::array<double, 7>& home,
                                           const ReachOptions& options) {
  AllArmsHome(rigs, tiles, home, options.home_timeout_s);
  // A look that only saw the ball (not centred in time: at its head box's edge, or behind a
  // hand) gives the other arm's look its turn; after a failed reach, the tiles' fallback goes on
  // only with a ball centred again.
  std::pair<int, BallTrack> first_try{-1, {}}, first_known{-1, {}};
  for (const std::size_t t : FirstTileOfEachArm(tiles)) {
    const BallTrack track = TrackBall(*rigs[t], options.track_timeout_s);
    if (track.tracked) return {static_cast<int>(t), track};
    if (track.known && first_known.first < 0) first_known = {static_cast<int>(t), track};
    if (first_try.first < 0) first_try = {static_cast<int>(t), track};
  }
  return first_known.first >= 0 ? first_known : first_try;
}

}  // namespace cubreach::demo
