#pragma once

/// @file
/// `trajectory` (the control socket; `cubreach/joint_trajectory` over DDS, docs/dds.md): one
/// joint group's joints along timed positions, as ros2_control's joint_trajectory_controller
/// takes a trajectory_msgs/JointTrajectory. The socket's thread validates it here and hands
/// the loop a fixed-size TrajectoryGoal; the loop follows it as the HOLD posture's moving
/// target (DaemonCycle), through the group's set-point limiter like every other command.

#include <array>
#include <cstddef>
#include <span>
#include <string>

#include "apps/cubreachd/protocol.h"
#include "control/safety/setpoint_limiter.h"
#include "hal/joint_group.h"

namespace cubreach::daemon {

inline constexpr std::size_t kMaxTrajectoryPoints = 64;
inline constexpr std::size_t kMaxTrajectoryJoints = 16;

/// A validated trajectory as the loop follows it. Plain, fixed size.
struct TrajectoryGoal {
  std::size_t group{0};  ///< index in the cycle's groups
  std::size_t num_joints{0};
  std::array<std::size_t, kMaxTrajectoryJoints> joints{};  ///< indices in the group
  std::size_t num_points{0};
  /// Seconds from the start, strictly increasing, the first > 0.
  std::array<double, kMaxTrajectoryPoints> time_s{};
  std::array<std::array<double, kMaxTrajectoryJoints>, kMaxTrajectoryPoints> positions{};  // rad
};

/// Checks `request`'s trajectory as joint_trajectory_controller's validate_trajectory_msg does,
/// against `groups` and the set-point limits `limits`, and fills `goal`. Returns "" when it
/// is valid, else why not: no joint names, a name twice, a joint no group has or joints of two
/// groups, no point or more than kMaxTrajectoryPoints, a point whose positions (or velocities)
/// are not one per joint or not finite, times not strictly increasing from > 0, a last point
/// that does not end at rest (velocities given and not zero), a position outside the joint's
/// limits less the margin (named with its point, value and range).
std::string ValidateTrajectory(const Request& request, std::span<hal::JointGroup* const> groups,
                               const control::SetpointLimiterConfig& limits, TrajectoryGoal* goal);

/// Where `goal` puts its joint k `t_s` seconds after it started from `from_k` (the joint's
/// position then): linear between the points (from `from_k` towards the first), the last
/// point's position after the end.
double TrajectoryPosition(const TrajectoryGoal& goal, std::size_t k, double from_k, double t_s);

}  // namespace cubreach::daemon
