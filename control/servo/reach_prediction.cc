#include "control/servo/reach_prediction.h"

#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

namespace cubreach::control {

ReachPrediction PredictReach(FeatureModel* model, const ServoConfig& servo, const JointVector& lo,
                             const JointVector& hi, const JointVector& q_start,
                             const ServoTarget& target, const ReachPredictionOptions& options) {
  if (!(options.dt_s > 0.0)) throw std::invalid_argument("reach prediction: dt_s must be positive");
  ImageServo rollout;
  rollout.Configure(servo, lo, hi);
  rollout.Start(target);
  ReachPrediction p;
  ServoInput in;
  in.dt_s = options.dt_s;
  in.q_command = q_start.cwiseMax(lo).cwiseMin(hi);
  JointVector next;
  // Converged is held until converged_hold_s has passed below the bound; every other final
  // status ends the rollout at once.
  while (true) {
    model->Predict(in.q_command, &in.features, &in.jacobian);
    const ServoStatus status = rollout.Step(in, &next);
    p.motion_rad += (next - in.q_command).cwiseAbs().sum();
    in.q_command = next;
    if (Finished(status)) {
      p.status = status;
      break;
    }
  }
  p.q_final = in.q_command;
  p.error_px = rollout.max_error_px();
  p.limited_joints = rollout.limited_joints();
  p.steps = rollout.steps();
  p.time_s = rollout.elapsed_s();
  const bool stalled = p.status == ServoStatus::kOutOfReach ||
                       p.status == ServoStatus::kNoProgress || p.status == ServoStatus::kTimeout;
  p.reachable =
      p.status == ServoStatus::kConverged || (stalled && p.error_px < options.unreachable_px);
  return p;
}

std::optional<ReachPrediction> PredictBallReach(
    FeatureModel* model, const ServoConfig& servo, const JointVector& lo, const JointVector& hi,
    const JointVector& q_start, const StereoRig& fixed_rig, const Eigen::Vector3d& p_RootBall,
    const Eigen::Matrix3d& R_RootWorld, const BallTargetConfig& ball,
    const ReachPredictionOptions& options) {
  const Eigen::Vector3d approach_World(ball.approach_world[0], ball.approach_world[1],
                                       ball.approach_world[2]);
  const BallTarget target =
      MakeBallTarget(fixed_rig, p_RootBall, R_RootWorld * approach_World, ball);
  if (!target.valid) return std::nullopt;
  return PredictReach(model, servo, lo, hi, q_start, target.servo, options);
}

std::string DescribeReachPrediction(const ReachPrediction& p,
                                    const std::vector<std::string>& joint_names) {
  if (p.status == ServoStatus::kConverged) {
    return fmt::format("the model's servo converges in {:.1f} s with {:.2f} rad of joint motion",
                       p.time_s, p.motion_rad);
  }
  if (p.status == ServoStatus::kFault) {
    return "the model's prediction is not finite along the way";
  }
  std::vector<std::string> limited;
  for (int j = 0; j < kNumModelJoints; ++j) {
    if (((p.limited_joints >> j) & 1u) == 0) continue;
    limited.push_back(static_cast<std::size_t>(j) < joint_names.size()
                          ? joint_names[static_cast<std::size_t>(j)]
                          : fmt::format("joint {}", j));
  }
  std::string s =
      fmt::format("the model's servo stalls {:.1f} px short ({})", p.error_px, ToString(p.status));
  if (!limited.empty()) {
    s += fmt::format(" with {} at the edge of the model's box", fmt::join(limited, ", "));
  }
  return s;
}

}  // namespace cubreach::control
