#pragma once

/// @file
/// One joint's motor board, as the simulator runs it at every physics step: control modes
/// (idle, position with a trajectory generator at the reference speed, direct set-points,
/// velocity with a command timeout), velocity and acceleration limits, and position limits that
/// the joint is never driven across. Its output is the joint velocity to hold for the next step
/// and the torque the motor may use for it (ODE's hinge motor then applies up to that torque).
/// Pure arithmetic: no ODE, no allocation, no locks.

#include <algorithm>
#include <cmath>

#include "hal/types.h"

namespace cubreach::sim {

struct MotorParameters {
  double min_position{-1.0};  ///< range the board keeps the joint in [rad]
  double max_position{1.0};
  double max_velocity{1.0};       ///< [rad/s]
  double max_acceleration{20.0};  ///< of the trajectory generator [rad/s²]
  double max_torque{1.0};         ///< [N·m]
  double idle_friction{0.3};      ///< gearbox friction when unpowered [N·m]
  double idle_damping{0.3};       ///< and its viscous part [N·m·s/rad]
  double position_gain{60.0};     ///< [1/s]
  double velocity_timeout{0.1};   ///< [s], 0 = never
};

/// Copyable value type.
class MotorBoard {
 public:
  struct Output {
    double velocity{0.0};    ///< joint velocity to hold over the next step [rad/s]
    double max_torque{0.0};  ///< torque the motor may apply for it [N·m]
    /// Idle: the torque grows by this much per rad/s of joint speed (a viscous brake that the
    /// world applies through the same velocity constraint, so it is unconditionally stable).
    double damping{0.0};
  };

  MotorBoard() = default;
  MotorBoard(const MotorParameters& p, double position) : p_(p) { Hold(position); }

  const MotorParameters& parameters() const { return p_; }
  hal::ControlMode mode() const { return mode_; }
  bool enabled() const { return enabled_; }
  double reference() const { return reference_; }
  double target() const { return target_; }
  double reference_velocity() const { return reference_speed_; }
  /// True in position mode once the trajectory has reached its target.
  bool motion_done() const { return mode_ != hal::ControlMode::kPosition || reference_ == target_; }

  /// Powers the joint (in idle mode) or removes power.
  void SetEnabled(bool enabled, double position) {
    enabled_ = enabled;
    if (!enabled) mode_ = hal::ControlMode::kIdle;
    Hold(position);
  }

  /// Switches mode; the joint holds where it is.
  void SetMode(hal::ControlMode mode, double position) {
    mode_ = enabled_ ? mode : hal::ControlMode::kIdle;
    Hold(position);
  }

  /// Position mode: move to `target` at the reference speed. Direct mode: track it at once.
  /// Targets are clipped to the range, as the firmware does.
  void SetPositionTarget(double target) {
    target_ = std::clamp(target, p_.min_position, p_.max_position);
    if (mode_ == hal::ControlMode::kDirect) reference_ = target_;
  }

  /// Velocity mode command; `now` restarts the timeout.
  void SetVelocityTarget(double velocity, double now) {
    velocity_target_ = std::clamp(velocity, -p_.max_velocity, p_.max_velocity);
    velocity_stamp_ = now;
  }

  void SetReferenceVelocity(double speed) {
    reference_speed_ = std::clamp(std::abs(speed), 0.0, p_.max_velocity);
  }

  /// One step of `dt` at time `now` with the joint at `position`.
  Output Update(double position, double dt, double now) {
    if (!enabled_ || mode_ == hal::ControlMode::kIdle) {
      reference_ = position;
      reference_velocity_ = 0.0;
      return {0.0, p_.idle_friction, p_.idle_damping};
    }
    // The loop acts on the error to the reference at the start of the step, and the reference
    // then moves on by its velocity: an ideal joint follows the reference exactly (no lead, no
    // overshoot) and an error decays by (1 − gain·dt) per step.
    const double error_now = reference_ - position;
    double feedforward = 0.0;
    switch (mode_) {
      case hal::ControlMode::kPosition: {
        const double error = target_ - reference_;
        const double speed =
            std::min(reference_speed_, std::sqrt(2.0 * p_.max_acceleration * std::abs(error)));
        const double wanted = std::copysign(speed, error);
        const double dv = p_.max_acceleration * dt;
        reference_velocity_ =
            std::clamp(wanted, reference_velocity_ - dv, reference_velocity_ + dv);
        const double next = reference_ + reference_velocity_ * dt;
        // Arrive exactly: never step past the target.
        if ((target_ - next) * error <= 0.0 || std::abs(error) < 1e-12) {
          reference_velocity_ = (target_ - reference_) / dt;
          reference_ = target_;
        } else {
          reference_ = next;
        }
        feedforward = reference_velocity_;
        if (reference_ == target_) reference_velocity_ = 0.0;
        break;
      }
      case hal::ControlMode::kDirect:
        reference_ = target_;
        reference_velocity_ = 0.0;
        break;
      case hal::ControlMode::kVelocity: {
        double wanted = velocity_target_;
        if (p_.velocity_timeout > 0.0 && now - velocity_stamp_ > p_.velocity_timeout) wanted = 0.0;
        const double dv = p_.max_acceleration * dt;
        reference_velocity_ =
            std::clamp(wanted, reference_velocity_ - dv, reference_velocity_ + dv);
        const double next =
            std::clamp(reference_ + reference_velocity_ * dt, p_.min_position, p_.max_position);
        feedforward = (next - reference_) / dt;
        if (next != reference_ + reference_velocity_ * dt) reference_velocity_ = 0.0;
        reference_ = next;
        break;
      }
      case hal::ControlMode::kIdle:
        break;
    }
    double velocity = feedforward + p_.position_gain * error_now;
    if (mode_ == hal::ControlMode::kDirect) velocity = p_.position_gain * (target_ - position);
    velocity = std::clamp(velocity, -p_.max_velocity, p_.max_velocity);
    // Approach a limit no faster than the position loop would settle onto it, so that the joint
    // cannot cross it within a step; beyond it (pushed there), drive back.
    velocity = std::min(velocity, p_.position_gain * (p_.max_position - position));
    velocity = std::max(velocity, p_.position_gain * (p_.min_position - position));
    return {velocity, p_.max_torque, 0.0};
  }

 private:
  void Hold(double position) {
    reference_ = std::clamp(position, p_.min_position, p_.max_position);
    target_ = reference_;
    reference_velocity_ = 0.0;
    velocity_target_ = 0.0;
  }

  MotorParameters p_{};
  hal::ControlMode mode_{hal::ControlMode::kIdle};
  bool enabled_{false};
  double reference_{0.0};           // the trajectory's position now
  double reference_velocity_{0.0};  // and its velocity
  double target_{0.0};
  double velocity_target_{0.0};
  double velocity_stamp_{0.0};
  double reference_speed_{0.5};
};

}  // namespace cubreach::sim
