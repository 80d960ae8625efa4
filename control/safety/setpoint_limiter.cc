#include "control/safety/setpoint_limiter.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::control {

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
}  // namespace

void SetpointLimiter::Configure(std::span<const hal::JointLimits> limits,
                                const SetpointLimiterConfig& config) {
  if (limits.empty() || limits.size() > static_cast<std::size_t>(kMaxLimitedJoints)) {
    throw std::invalid_argument(
        fmt::format("set-point limiter: {} joints (1 to {} supported)", limits.size(),
                    kMaxLimitedJoints));
  }
  if (!(config.position_margin_deg >= 0.0) || !(config.velocity_fraction > 0.0) ||
      !(config.max_velocity_deg_s >= 0.0)) {
    throw std::invalid_argument("set-point limiter: margin must be >= 0 and speeds > 0");
  }
  const double margin = config.position_margin_deg * kDegToRad;
  for (std::size_t i = 0; i < limits.size(); ++i) {
    const hal::JointLimits& l = limits[i];
    if (!(l.max_position - l.min_position > 2.0 * margin)) {
      throw std::invalid_argument(fmt::format(
          "set-point limiter: joint {} range [{:.4f}, {:.4f}] rad leaves no room for a {:.1f} deg "
          "margin",
          i, l.min_position, l.max_position, config.position_margin_deg));
    }
    if (!(l.max_velocity > 0.0)) {
      throw std::invalid_argument(
          fmt::format("set-point limiter: joint {} has max_velocity {} (must be > 0)", i,
                      l.max_velocity));
    }
    hard_lo_[i] = l.min_position;
    hard_hi_[i] = l.max_position;
    lo_[i] = l.min_position + margin;
    hi_[i] = l.max_position - margin;
    double v = l.max_velocity * config.velocity_fraction;
    if (config.max_velocity_deg_s > 0.0) v = std::min(v, config.max_velocity_deg_s * kDegToRad);
    vmax_[i] = v;
  }
  num_joints_ = static_cast<int>(limits.size());
  has_last_ = false;
}

void SetpointLimiter::TakeLimitsOf(const SetpointLimiter& configured) {
  const Array last = last_;
  const bool keep_last = has_last_ && configured.num_joints_ == num_joints_;
  *this = configured;
  // Through Reset: the kept set-point is clamped into the new hard limits.
  if (keep_last)
    (void)Reset(std::span<const double>(last.data(), static_cast<std::size_t>(num_joints_)));
}

bool SetpointLimiter::Reset(std::span<const double> positions) {
  if (positions.size() != static_cast<std::size_t>(num_joints_)) return false;
  for (double p : positions) {
    if (!std::isfinite(p)) return false;
  }
  for (std::size_t i = 0; i < positions.size(); ++i) {
    // A measurement may lie a hair beyond the hard limit (the boards let a joint be pushed);
    // never remember a set-point outside it.
    last_[i] = std::clamp(positions[i], hard_lo_[i], hard_hi_[i]);
  }
  has_last_ = true;
  return true;
}

LimitReport SetpointLimiter::Limit(std::span<const double> desired, double dt_s,
                                   std::span<double> out, std::span<const double> max_speed) {
  LimitReport report;
  const auto n = static_cast<std::size_t>(num_joints_);
  bool finite = desired.size() == n && out.size() == n && std::isfinite(dt_s) && dt_s >= 0.0 &&
                has_last_;
  for (std::size_t i = 0; finite && i < n; ++i) finite = std::isfinite(desired[i]);
  if (!finite) {
    report.rejected = true;
    for (std::size_t i = 0; i < std::min(n, out.size()); ++i) out[i] = last_[i];
    return report;
  }
  for (std::size_t i = 0; i < n; ++i) {
    double target = desired[i];
    if (target < lo_[i] || target > hi_[i]) {
      target = std::clamp(target, lo_[i], hi_[i]);
      report.position_clamped |= 1u << i;
    }
    double speed = vmax_[i];
    if (max_speed.size() == n && max_speed[i] >= 0.0) speed = std::min(speed, max_speed[i]);
    const double max_step = speed * dt_s;
    double step = target - last_[i];
    if (std::abs(step) > max_step) {
      step = std::copysign(max_step, step);
      report.velocity_clamped |= 1u << i;
    }
    last_[i] += step;
    out[i] = last_[i];
  }
  return report;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::SetpointLimiterConfig>::Describe(
    Fields<control::SetpointLimiterConfig>* f) {
  using C = control::SetpointLimiterConfig;
  f->Add("position_margin_deg", &C::position_margin_deg,
         "Set-points stay this far inside each joint's limits [deg]", Range{0.0, 30.0});
  f->Add("velocity_fraction", &C::velocity_fraction,
         "Set-point speed limit as a fraction of each joint's max_velocity", Range{0.01, 1.0});
  f->Add("max_velocity_deg_s", &C::max_velocity_deg_s,
         "Absolute cap on every joint's set-point speed [deg/s]; 0 = none", Range{0.0, 1000.0});
}
}  // namespace cubreach::config
