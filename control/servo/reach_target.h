#pragma once

/// @file
/// The ball task's target, in image space at the fixed (babbling) head pose.
///
/// Where the palm goes: not the ball's centre — the servo would push the hand through the ball
/// and shove it away (the simulated ball is free to roll) — but a pre-grasp point: on the
/// line from the ball's centre along the approach direction a (from the ball towards where
/// the hand comes from), with the palm marker's surface `clearance_m` from the ball's:
///
///   p_palm = p_ball + (r_ball + clearance + r_marker) · a.
///
/// Which way the palm faces: the back marker sits behind the palm (≈ 44 mm along the palm's
/// inward normal), so a second target p_back = p_palm + back_offset · a, servoed in the null
/// space of the palm marker's (ServoTarget::secondary), turns the palm towards the ball without
/// disturbing the palm's convergence. Both points are projected into both eyes at the fixed
/// head pose: the learned model only knows that pose.

#include <Eigen/Core>

#include "control/gaze/stereo_rig.h"
#include "control/servo/image_servo.h"
#include "core/config_schema.h"

namespace cubreach::control {

struct BallTargetConfig {
  double ball_radius_m{0.04};    ///< known ball radius [m]
  double marker_radius_m{0.009};  ///< the palm marker's radius [m]
  double clearance_m{0.01};       ///< gap between the palm marker and the ball [m]
  /// The palm goes first to a waypoint this much farther out along the approach, then in to the
  /// pre-grasp point along it: a path straight at the pre-grasp point from below or the side
  /// runs the fingers into the ball and rolls it away (27 of the 37 learnt failures of the
  /// workspace benchmark had moved it) [m]. 0: straight to the pre-grasp point.
  double standoff_m{0.03};
  /// The waypoint is passed once the palm is this close to it in both eyes [px]; a servo that
  /// stalls short of it (the waypoint outside the box) goes on to the pre-grasp point.
  double standoff_px{3.0};
  /// Direction from the ball towards the pre-grasp point, in the world frame (x forward, y
  /// left, z up); normalised on use.
  std::array<double, 3> approach_world{0.0, -0.5, 1.0};
  bool orient_palm{true};        ///< add the back marker as a secondary target
  double back_offset_m{0.044};   ///< back marker behind the palm marker along the normal [m]
  double secondary_weight{0.5};
  int palm_marker{0};
  int back_marker{1};
};

struct BallTarget {
  bool valid{false};
  Eigen::Vector3d p_RootPalm{0, 0, 0};  ///< where the palm marker goes
  Eigen::Vector3d p_RootBack{0, 0, 0};  ///< where the back marker is steered
  ServoTarget servo{};
};

/// The orthogonal projector onto the span of ∂(u_L, v_L, u_R, v_R)/∂p at root-frame point
/// `p_Root` (rank 3): the image motions a 3D point there can make (ServoTarget::stereo_points).
/// Identity when the point is behind an eye. Real-time safe.
Eigen::Matrix4d StereoPointProjector(const StereoRig& rig, const Eigen::Vector3d& p_Root);

/// The target for a ball at `p_RootBall`, seen by the cameras of `fixed_rig`; `approach_Root`
/// is the approach direction in the root frame (unit). Invalid when a point is behind an eye.
/// Real-time safe.
BallTarget MakeBallTarget(const StereoRig& fixed_rig, const Eigen::Vector3d& p_RootBall,
                          const Eigen::Vector3d& approach_Root, const BallTargetConfig& config);

/// The approach's waypoint: MakeBallTarget with the palm `standoff_m` farther out along the
/// approach (the palm's orientation target moved with it).
BallTarget MakeStandoffTarget(const StereoRig& fixed_rig, const Eigen::Vector3d& p_RootBall,
                              const Eigen::Vector3d& approach_Root,
                              const BallTargetConfig& config);

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::BallTargetConfig> {
  static void Describe(Fields<control::BallTargetConfig>* f);
};
}  // namespace cubreach::config
