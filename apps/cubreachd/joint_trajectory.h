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
  /// Every point has velocities: the path is the cubic through positions and velocities.
  bool has_velocities{false};
  std::array<std::array<double, kMaxTrajectoryJoints>, kMaxTrajectoryPoints> velocities{};  // rad/s
  /// Time 0 from the decision [s] (Request::start_in_s).
  double start_in_s{0.0};
};

/// Checks `request`'s trajectory as joint_trajectory_controller's validate_trajectory_msg does,
/// against `groups` and the set-point limits `limits`, and fills `goal`. Returns "" when it
/// is valid, else why not: no joint names, a name twice, a joint no group has or joints of two
/// groups, no point or more than kMaxTrajectoryPoints, a point whose positions (or velocities)
/// are not one per joint or not finite, times not strictly increasing from > 0, a last point
/// that does not end at rest (velocities given and not zero), a position outside the joint's
/// limits less the margin (named with its point, value and range), a start more than
/// kMaxTrajectoryStartInS ahead or an end already past (start_in_s + the last time ≤ 0).
std::string ValidateTrajectory(const Request& request, std::span<hal::JointGroup* const> groups,
                               const control::SetpointLimiterConfig& limits, TrajectoryGoal* goal);

/// Where `goal` puts its joint k at `t_s` seconds of its time (0 at its start; `from_k`, the
/// joint's position when it was taken, until then), as joint_trajectory_controller
/// interpolates: linear between positions, or, when every point has velocities, the cubic
/// (Hermite) through each segment's end positions and velocities (at rest at `from_k`); the
/// last point's position after the end.
double TrajectoryPosition(const TrajectoryGoal& goal, std::size_t k, double from_k, double t_s);

}  // namespace cubreach::daemon
