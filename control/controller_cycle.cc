#include "control/controller_cycle.h"

#include <algorithm>

namespace cubreach::control {

namespace {
hal::Status Worse(hal::Status a, hal::Status b) {
  return a != hal::Status::kOk ? a : b;
}
}  // namespace

GroupCommand ControllerCommandOf(const ControllerCommands& commands, bool arm) {
  GroupCommand command;
  if (!commands.commanding) return command;
  command.kind = GroupCommand::Kind::kPositions;
  command.mode = hal::ControlMode::kDirect;
  command.restart = commands.start;
  command.target =
      arm ? std::span<const double>(commands.arm) : std::span<const double>(commands.head);
  return command;
}

ControllerWrite ControllerWriteOf(const GroupOutput& arm, hal::Status arm_status,
                                  const GroupOutput& head, hal::Status head_status) {
  ControllerWrite write;
  // What the limiters let out last: the set-points the motors follow (after a refused write,
  // the ones before it).
  for (std::size_t j = 0; j < write.arm.size(); ++j)
    write.arm[j] = arm.limiter().last(static_cast<int>(j));
  for (std::size_t j = 0; j < write.head.size(); ++j)
    write.head[j] = head.limiter().last(static_cast<int>(j));
  write.clamped_joints = arm.report().position_clamped | (head.report().position_clamped << 8);
  write.status = Worse(arm_status, head_status);
  write.guarded = arm.guarded();
  write.guard_clearance = arm.guard_clearance();
  return write;
}

ControllerCycle::ControllerCycle(Controller* controller, hal::JointGroup* arm,
                                 hal::JointGroup* head)
    : controller_(controller), arm_(arm), head_(head) {
  arm_state_.Resize(arm_->num_joints());
  head_state_.Resize(head_->num_joints());
  arm_output_.Configure(arm_->limits(), controller_->config().arm_limits);
  head_output_.Configure(head_->limits(), controller_->config().head_limits);
  arm_output_.SetGuard(&controller_->workspace_guard());
}

void ControllerCycle::RetuneLimits(const SetpointLimiterConfig& arm,
                                   const SetpointLimiterConfig& head) {
  SetpointLimiter arm_limiter, head_limiter;
  arm_limiter.Configure(arm_->limits(), arm);
  head_limiter.Configure(head_->limits(), head);
  arm_output_.mutable_limiter().TakeLimitsOf(arm_limiter);  // after both are known good
  head_output_.mutable_limiter().TakeLimitsOf(head_limiter);
}

void ControllerCycle::Run(std::int64_t now_ns, double dt_s) {
  // --- read
  ControllerInputs in;
  in.now_ns = now_ns;
  in.dt_s = dt_s;
  in.read_status = Worse(arm_->Read(&arm_state_), head_->Read(&head_state_));
  in.arm = &arm_state_;
  in.head = &head_state_;
  in.arm_limiter = &arm_output_.limiter();
  in.head_limiter = &head_output_.limiter();
  // --- behaviour
  ControllerCommands commands;
  controller_->Cycle(in, &commands);
  // --- limit
  const GroupCommand arm = ControllerCommandOf(commands, true);
  const GroupCommand head = ControllerCommandOf(commands, false);
  arm_output_.Limit(arm, arm_state_, dt_s);
  head_output_.Limit(head, head_state_, dt_s);
  // --- write
  const hal::Status arm_status = arm_output_.Write(arm, arm_);
  const hal::Status head_status = head_output_.Write(head, head_);
  // --- telemetry
  controller_->Publish(ControllerWriteOf(arm_output_, arm_status, head_output_, head_status));
}

}  // namespace cubreach::control
