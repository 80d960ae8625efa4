#pragma once

/// @file
/// What a reach would do, asked of the feature model before the arm moves: the servo law
/// (ImageServo, the same gains, joint box and stall rules) rolled out on the model alone — the
/// features are the model's own prediction at each step, the Jacobian its own — from the
/// posture the servo would start at. The robot is not involved.
///
/// A rollout that converges says the model knows a posture inside its box that reaches the
/// target, and how far the joints travel to get there (the predicted motion). One that stalls
/// with joints at the box's edges says the model knows none: the target is outside the learnt
/// workspace, and the reach is refused with that reason instead of being chased (D3.5's
/// servo would push against the limits until its time ran out).
///
/// Not real-time: a rollout is up to timeout_s / dt_s model evaluations with the Jacobian (a
/// few thousand, ~20 µs each). It calls `model->Predict`, so it must run on the thread that
/// owns the model, or on a model of its own.

#include <cstdint>
#include <string>
#include <vector>

#include <optional>

#include "control/feature_model.h"
#include "control/gaze/stereo_rig.h"
#include "control/servo/image_servo.h"
#include "control/servo/reach_target.h"

namespace cubreach::control {

struct ReachPredictionOptions {
  double dt_s{0.01};  ///< rollout step [s]: the servo's gains are per second, so any step works
  /// A stalled rollout whose largest controlled point is still this far from its target is
  /// predicted unreachable [px]; a smaller shortfall may be the model's own error, and the
  /// reach is tried (the servo then corrects with what the eyes see). At the box's edges a
  /// learnt model errs by a few pixels (held-out largest errors of 3–8 px): its rollout to the
  /// demo's ball, which the servo reaches, stalls 3.7 px short. 10 px is ~2 cm at the table.
  double unreachable_px{10.0};
};

struct ReachPrediction {
  ServoStatus status{ServoStatus::kIdle};  ///< how the rollout ended
  bool reachable{false};                   ///< converged, or stalled within unreachable_px
  JointVector q_final{JointVector::Zero()};
  double error_px{0.0};             ///< largest controlled point's predicted error at the end [px]
  double motion_rad{0.0};           ///< joint-space path length of the rollout (Σ |Δq|) [rad]
  std::uint32_t limited_joints{0};  ///< bit j: joint j was held at the box's edge at the end
  std::int64_t steps{0};
  double time_s{0.0};  ///< simulated servo time of the rollout [s]
};

/// Rolls the servo out on `model` from `q_start` towards `target`, in the box [lo, hi].
/// Throws std::invalid_argument for a bad servo config or an inverted box.
ReachPrediction PredictReach(FeatureModel* model, const ServoConfig& servo, const JointVector& lo,
                             const JointVector& hi, const JointVector& q_start,
                             const ServoTarget& target, const ReachPredictionOptions& options = {});

/// The ball task's rollout: the target the controller aims at for a ball at `p_RootBall`
/// (MakeBallTarget at `fixed_rig`, the approach direction turned into the root frame by
/// `R_RootWorld`), then PredictReach. None when that target is invalid (a point behind an eye:
/// the reach itself fails with that reason).
std::optional<ReachPrediction> PredictBallReach(
    FeatureModel* model, const ServoConfig& servo, const JointVector& lo, const JointVector& hi,
    const JointVector& q_start, const StereoRig& fixed_rig, const Eigen::Vector3d& p_RootBall,
    const Eigen::Matrix3d& R_RootWorld, const BallTargetConfig& ball,
    const ReachPredictionOptions& options = {});

/// "converged in 1.2 s, 0.85 rad of joint motion" / "stalls 12.3 px short with r_elbow and
/// r_wrist_pitch at the box's edge" — the reason a reach is tried or refused. `joint_names`
/// names the six modelled joints (may be shorter: then "joint j").
std::string DescribeReachPrediction(const ReachPrediction& prediction,
                                    const std::vector<std::string>& joint_names);

}  // namespace cubreach::control
