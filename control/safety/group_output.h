#pragma once

/// @file
/// One joint group's way from a cycle's command to its motors: the group's one set-point
/// limiter, its set-points, and the cycle's limit and write phases. cubreachd has one per
/// joint group (DaemonCycle::Run); the lock-step rigs one each for the arm and the head
/// (control/controller_cycle.h). Whatever commands a group (a posture, babbling, the servo,
/// the gaze), its set-points leave through here.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "control/safety/setpoint_limiter.h"
#include "control/safety/workspace_guard.h"
#include "hal/joint_group.h"

namespace cubreach::control {

/// What a cycle's behaviour asks of one joint group; the limit and write phases carry it out.
/// Plain; `target` must stay valid until the write phase.
struct GroupCommand {
  enum class Kind : std::uint8_t {
    kNone,       ///< nothing this cycle: the group follows its last set-point
    kIdle,       ///< to idle (no set-points)
    kPositions,  ///< `target` through the limiter, as set-points in `mode`
  };
  Kind kind{Kind::kNone};
  hal::ControlMode mode{hal::ControlMode::kPosition};  ///< kPositions: kPosition or kDirect
  /// The limiter starts from the measured positions first, so that the command does not jump.
  bool restart{false};
  std::span<const double> target{};
};

/// Copyable. Configure before the loop; Limit and Write are real-time safe.
class GroupOutput {
 public:
  /// Configures the limiter and sizes the set-points. Throws as SetpointLimiter::Configure.
  void Configure(std::span<const hal::JointLimits> limits, const SetpointLimiterConfig& config);

  /// The limit phase: `command`'s target (kPositions) clamped into set-points, from
  /// `measured` when it restarts. Clears the report for any other command.
  const LimitReport& Limit(const GroupCommand& command, const hal::JointState& measured,
                           double dt_s);
  /// The write phase: the mode switch when needed, then the set-points. Returns the group's
  /// answer: kUnsupported for a group that cannot take the mode (a locked group),
  /// kInvalidArgument when there is no finite set-point to write. When the group took
  /// nothing, the limiter goes back to where the limit phase started (after its restart), so
  /// that its last set-point stays the one the motors follow.
  hal::Status Write(const GroupCommand& command, hal::JointGroup* group);

  /// The arm's guard (not owned; null: none): the limit phase holds the last set-points when
  /// the new ones would bring the arm closer than the clearance to the table or the body, and
  /// closer than the last ones did (so that an arm found too close may still move away).
  void SetGuard(const WorkspaceGuard* guard) { guard_ = guard; }
  /// The last limit phase held the set-points for the guard, and why.
  bool guarded() const { return guarded_; }
  const Clearance& guard_clearance() const { return guard_clearance_; }

  const SetpointLimiter& limiter() const { return limiter_; }
  SetpointLimiter& mutable_limiter() { return limiter_; }
  /// The set-points of the last limit phase.
  std::span<const double> setpoints() const { return setpoints_; }
  const LimitReport& report() const { return report_; }

 private:
  SetpointLimiter limiter_;
  SetpointLimiter before_;  // the limiter as the limit phase found it (after the restart)
  std::vector<double> setpoints_;
  LimitReport report_{};
  const WorkspaceGuard* guard_{nullptr};
  std::array<double, kMaxLimitedJoints> last_setpoints_{};
  bool guarded_{false};
  Clearance guard_clearance_{};
};

}  // namespace cubreach::control
