#pragma once

/// @file
/// The controller's cycle where it commands the only groups: the lock-step rigs of `cubreach
/// demo` (apps/common/reach_session.h) and the controller's tests. In order, once each:
/// read the arm and the head → Controller::Cycle → one limiter per group → write both →
/// Controller::Publish. cubreachd's DaemonCycle::Run is the same cycle over every group of
/// the robot, through the same pieces: ControllerCommandOf and ControllerWriteOf below, and
/// control::GroupOutput.

#include <cstdint>

#include "control/controller.h"
#include "control/safety/group_output.h"
#include "hal/joint_group.h"

namespace cubreach::control {

/// The controller's commands for the arm (`arm` true) or the head as a group command.
GroupCommand ControllerCommandOf(const ControllerCommands& commands, bool arm);

/// How the arm's and the head's commands were carried out (their outputs after the write
/// phase and the groups' answers), for Controller::Publish.
ControllerWrite ControllerWriteOf(const GroupOutput& arm, hal::Status arm_status,
                                  const GroupOutput& head, hal::Status head_status);

/// Not copyable (holds pointers to its groups and controller).
class ControllerCycle {
 public:
  /// `controller`, `arm` and `head` must outlive this object. The limiters take the
  /// controller's config (arm_limits, head_limits).
  ControllerCycle(Controller* controller, hal::JointGroup* arm, hal::JointGroup* head);
  ControllerCycle(const ControllerCycle&) = delete;
  ControllerCycle& operator=(const ControllerCycle&) = delete;

  /// One cycle at robot time `now_ns` (period `dt_s`). Real-time safe.
  void Run(std::int64_t now_ns, double dt_s);

  /// New set-point limits between two cycles (a reload of `limits`): every set-point from
  /// the next cycle on is clamped by them, starting from the last one. Throws
  /// std::invalid_argument (nothing changed) for limits a group cannot take.
  void RetuneLimits(const SetpointLimiterConfig& arm, const SetpointLimiterConfig& head);

  const GroupOutput& arm_output() const { return arm_output_; }
  const GroupOutput& head_output() const { return head_output_; }

 private:
  Controller* controller_;
  hal::JointGroup* arm_;
  hal::JointGroup* head_;
  hal::JointState arm_state_, head_state_;
  GroupOutput arm_output_, head_output_;
};

}  // namespace cubreach::control
