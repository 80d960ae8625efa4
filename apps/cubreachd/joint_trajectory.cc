#include "apps/cubreachd/joint_trajectory.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

namespace cubreach::daemon {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

bool AllFinite(const std::vector<double>& values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

}  // namespace

std::string ValidateTrajectory(const Request& request, std::span<hal::JointGroup* const> groups,
                               const control::SetpointLimiterConfig& limits, TrajectoryGoal* goal) {
  const std::vector<std::string>& names = request.joint_names;
  if (names.empty()) return "no joint_names";
  if (names.size() > kMaxTrajectoryJoints) {
    return fmt::format("{} joints; at most {}", names.size(), kMaxTrajectoryJoints);
  }
  *goal = TrajectoryGoal{};
  goal->num_joints = names.size();
  std::size_t group = groups.size();
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (std::find(names.begin(), names.begin() + static_cast<std::ptrdiff_t>(k), names[k]) !=
        names.begin() + static_cast<std::ptrdiff_t>(k)) {
      return fmt::format("joint '{}' is named twice", names[k]);
    }
    bool found = false;
    for (std::size_t g = 0; g < groups.size() && !found; ++g) {
      const auto joints = groups[g]->joint_names();
      const auto it = std::find(joints.begin(), joints.end(), names[k]);
      if (it == joints.end()) continue;
      if (group != groups.size() && group != g) {
        return fmt::format("joints of two groups ({} and {}): a trajectory moves one group",
                           groups[group]->name(), groups[g]->name());
      }
      group = g;
      goal->joints[k] = static_cast<std::size_t>(it - joints.begin());
      found = true;
    }
    if (!found) return fmt::format("no joint group has a joint '{}'", names[k]);
  }
  goal->group = group;

  const std::vector<TrajectoryPoint>& points = request.points;
  if (points.empty()) return "no points";
  if (points.size() > kMaxTrajectoryPoints) {
    return fmt::format("{} points; at most {}", points.size(), kMaxTrajectoryPoints);
  }
  goal->num_points = points.size();
  const std::span<const hal::JointLimits> joint_limits = groups[group]->limits();
  const double margin = limits.position_margin_deg * kDegToRad;
  double last_time = 0.0;
  for (std::size_t p = 0; p < points.size(); ++p) {
    const TrajectoryPoint& point = points[p];
    if (point.positions.size() != names.size()) {
      return fmt::format("point {}: {} positions for {} joints", p, point.positions.size(),
                         names.size());
    }
    if (!point.velocities.empty() && point.velocities.size() != names.size()) {
      return fmt::format("point {}: {} velocities for {} joints", p, point.velocities.size(),
                         names.size());
    }
    if (!AllFinite(point.positions) || !AllFinite(point.velocities)) {
      return fmt::format("point {}: a value is not finite", p);
    }
    if (!(point.time_from_start_s > last_time) || !std::isfinite(point.time_from_start_s)) {
      return p == 0
                 ? fmt::format("point 0 at {} s: the first point must come after the start",
                               point.time_from_start_s)
                 : fmt::format("point {} at {} s: times must increase strictly (point {} at {} s)",
                               p, point.time_from_start_s, p - 1, last_time);
    }
    last_time = point.time_from_start_s;
    goal->time_s[p] = point.time_from_start_s;
    for (std::size_t k = 0; k < names.size(); ++k) {
      const hal::JointLimits& l = joint_limits[goal->joints[k]];
      const double lo = l.min_position + margin, hi = l.max_position - margin;
      const double q = point.positions[k];
      if (q < lo || q > hi) {
        return fmt::format(
            "point {}: joint '{}' at {:.4f} rad is outside its limits less the margin "
            "[{:.4f}, {:.4f}] rad",
            p, names[k], q, lo, hi);
      }
      goal->positions[p][k] = q;
    }
  }
  goal->has_velocities = std::all_of(
      points.begin(), points.end(), [](const TrajectoryPoint& p) { return !p.velocities.empty(); });
  if (goal->has_velocities) {
    for (std::size_t p = 0; p < points.size(); ++p) {
      std::copy(points[p].velocities.begin(), points[p].velocities.end(),
                goal->velocities[p].begin());
    }
  }
  if (!(request.start_in_s <= kMaxTrajectoryStartInS)) {
    return fmt::format("it starts in {} s; at most {} s ahead", request.start_in_s,
                       kMaxTrajectoryStartInS);
  }
  if (request.start_in_s + last_time <= 0.0) {
    return fmt::format("it ended {} s ago", -(request.start_in_s + last_time));
  }
  goal->start_in_s = request.start_in_s;
  const std::vector<double>& last_velocities = points.back().velocities;
  if (std::any_of(last_velocities.begin(), last_velocities.end(),
                  [](double v) { return v != 0.0; })) {
    return "the last point's velocities are not zero: a trajectory ends at rest";
  }
  return "";
}

double TrajectoryPosition(const TrajectoryGoal& goal, std::size_t k, double from_k, double t_s) {
  double t0 = 0.0, q0 = from_k, v0 = 0.0;
  for (std::size_t p = 0; p < goal.num_points; ++p) {
    const double t1 = goal.time_s[p], q1 = goal.positions[p][k];
    const double v1 = goal.has_velocities ? goal.velocities[p][k] : 0.0;
    if (t_s < t1) {
      const double h = t1 - t0, s = std::max(0.0, t_s - t0) / h;
      if (!goal.has_velocities) return q0 + (q1 - q0) * s;
      const double s2 = s * s, s3 = s2 * s;
      return (2 * s3 - 3 * s2 + 1) * q0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * q1 +
             (s3 - s2) * h * v1;
    }
    t0 = t1;
    q0 = q1;
    v0 = v1;
  }
  return q0;
}

}  // namespace cubreach::daemon
