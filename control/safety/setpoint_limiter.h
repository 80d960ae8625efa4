#pragma once

/// @file
/// The last thing between a controller and the motors: whatever set-points the servo, the gaze
/// controller or the babbling ask for, what leaves the controller stays inside the joint
/// limits by a margin and moves no faster than a velocity limit. A bad request (NaN, wrong
/// size) holds the last set-point. The daemon's fault monitor sits next to it (issue 8).
///
/// Why a margin: the motor boards stop a joint at its published limits; a controller that
/// keeps away from them never rests on a mechanical stop, and the learned model, trained
/// inside the babbling box, is not asked about poses it never saw.

#include <array>
#include <cstdint>
#include <span>

#include "core/config_schema.h"
#include "hal/types.h"

namespace cubreach::control {

/// Most joints one limiter handles (the iCub arm has 7, the head 6).
inline constexpr int kMaxLimitedJoints = 16;

struct SetpointLimiterConfig {
  double position_margin_deg{3.0};  ///< set-points stay this far inside the joint limits
  /// Velocity limit as a fraction of each joint's published max_velocity.
  double velocity_fraction{0.5};
  /// Absolute cap on every joint's set-point speed [deg/s] (0 = none).
  double max_velocity_deg_s{60.0};
};

/// What Limit() did.
struct LimitReport {
  std::uint32_t position_clamped{0};  ///< bit i: joint i was held inside its limits
  std::uint32_t velocity_clamped{0};  ///< bit i: joint i's step was cut to its speed limit
  bool rejected{false};               ///< the request was not finite: the last set-point held
};

/// Copyable value type. Configure and Reset may be called from any thread while the loop is
/// not using the limiter; Limit is real-time safe (no allocation, lock, exception).
class SetpointLimiter {
 public:
  SetpointLimiter() = default;

  /// Sets the joints' limits. Throws std::invalid_argument when there are more than
  /// kMaxLimitedJoints joints, a margin leaves no room, or a speed is not positive.
  void Configure(std::span<const hal::JointLimits> limits, const SetpointLimiterConfig& config);

  /// Takes the limits and configuration of `configured`, keeping this limiter's last set-point
  /// (when it has one for as many joints) so that a motion on its way goes on from where it is:
  /// how new limits (a reload, a retune) reach a running limiter. Real-time safe.
  void TakeLimitsOf(const SetpointLimiter& configured);

  /// Starts from `positions` (normally the measured joints) as the last set-point.
  /// Real-time safe. Returns false on a size mismatch or non-finite value.
  bool Reset(std::span<const double> positions);

  /// Clamps `desired` for a cycle of `dt_s` seconds into `out` (which may alias `desired`)
  /// and remembers it as the last set-point. The output moves towards the allowed box at no
  /// more than the speed limit, so that a controller started outside the box (inside the hard
  /// limits) is brought in smoothly instead of jumped. Real-time safe.
  /// `max_speed` (optional, one per joint [rad/s]) lowers the speed limit for this call, e.g.
  /// so that every joint of a move arrives together.
  LimitReport Limit(std::span<const double> desired, double dt_s, std::span<double> out,
                    std::span<const double> max_speed = {});

  int num_joints() const { return num_joints_; }
  bool configured() const { return num_joints_ > 0; }
  /// The allowed box (limits minus margin) and the speed limit of joint i.
  double min_position(int i) const { return lo_[static_cast<std::size_t>(i)]; }
  double max_position(int i) const { return hi_[static_cast<std::size_t>(i)]; }
  double max_velocity(int i) const { return vmax_[static_cast<std::size_t>(i)]; }
  /// The published (hard) limits of joint i.
  double hard_min_position(int i) const { return hard_lo_[static_cast<std::size_t>(i)]; }
  double hard_max_position(int i) const { return hard_hi_[static_cast<std::size_t>(i)]; }
  /// The last set-point of joint i.
  double last(int i) const { return last_[static_cast<std::size_t>(i)]; }
  bool has_last() const { return has_last_; }

 private:
  using Array = std::array<double, kMaxLimitedJoints>;
  int num_joints_{0};
  Array lo_{}, hi_{}, hard_lo_{}, hard_hi_{}, vmax_{}, last_{};
  bool has_last_{false};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::SetpointLimiterConfig> {
  static void Describe(Fields<control::SetpointLimiterConfig>* f);
};
}  // namespace cubreach::config
