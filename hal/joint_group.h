#pragma once

/// @file
/// A group of joints driven together (an arm, the head, the torso).

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "hal/lifecycle.h"
#include "hal/types.h"

namespace cubreach::hal {

/// The state of a joint group, sized once (Resize) and then filled by Read() in place.
struct JointState {
  std::vector<double> position;   ///< [rad]
  std::vector<double> velocity;   ///< [rad/s]
  std::vector<FaultMask> faults;  ///< per joint
  std::int64_t stamp_ns{0};       ///< when the newest value was measured, on the robot's clock

  void Resize(std::size_t num_joints) {
    position.assign(num_joints, 0.0);
    velocity.assign(num_joints, 0.0);
    faults.assign(num_joints, kNoFault);
  }
  FaultMask any_fault() const {
    FaultMask all = kNoFault;
    for (FaultMask f : faults) all |= f;
    return all;
  }
};

/// Joints of one part of the robot, in the part's own order (for the iCub arm: shoulder
/// pitch, shoulder roll, shoulder yaw, elbow, wrist pronosupination, wrist pitch, wrist yaw).
///
/// Threading: Read, Write*, SetControlMode, control_mode, lifecycle, Activate and Deactivate are
/// real-time safe (they never block, allocate or throw) and are called from the control loop
/// only. Enable and Disable may block and are called from a non-real-time thread while the loop
/// is not commanding.
class JointGroup {
 public:
  JointGroup() = default;
  JointGroup(const JointGroup&) = delete;
  JointGroup& operator=(const JointGroup&) = delete;
  virtual ~JointGroup() = default;

  virtual const std::string& name() const = 0;
  virtual std::span<const std::string> joint_names() const = 0;
  virtual std::span<const JointLimits> limits() const = 0;
  std::size_t num_joints() const { return joint_names().size(); }
  virtual bool SupportsMode(ControlMode mode) const = 0;

  /// Copies the latest known state into `state` (sized with Resize(num_joints())).
  /// Returns kFault when any joint is faulted (the state is still filled).
  virtual Status Read(JointState* state) = 0;

  /// Position set-points [rad], one per joint, in kPosition or kDirect mode.
  virtual Status WritePositions(std::span<const double> positions) = 0;

  /// Velocity set-points [rad/s] in kVelocity mode.
  virtual Status WriteVelocities(std::span<const double> velocities) {
    (void)velocities;
    return Status::kUnsupported;
  }

  /// Reference speeds [rad/s] for kPosition moves, one per joint.
  virtual Status SetReferenceVelocities(std::span<const double> velocities) {
    (void)velocities;
    return Status::kUnsupported;
  }

  /// Switches every joint of the group to `mode`. kIdle is always accepted.
  virtual Status SetControlMode(ControlMode mode) = 0;
  virtual ControlMode control_mode() const = 0;

  /// Powers the joints (commands are accepted after this) / removes power.
  virtual Status Enable() = 0;
  virtual Status Disable() = 0;
  virtual bool enabled() const = 0;

  /// Where the group is in its lifecycle (hal/lifecycle.h). A backend without one of its own
  /// is active while enabled.
  virtual Lifecycle lifecycle() const {
    return enabled() ? Lifecycle::kActive : Lifecycle::kInactive;
  }
  /// kInactive -> kActive: commands are taken again, the set-points starting from the measured
  /// positions (the current mode is sent again). kOk when already active, kFault in kError (the
  /// device is not restored yet), kNotEnabled when the group is not powered.
  virtual Status Activate() { return enabled() ? Status::kOk : Status::kNotEnabled; }
  /// kActive -> kInactive: commands are refused from now on; the joints keep what they were
  /// last told. kUnsupported for a backend without a lifecycle.
  virtual Status Deactivate() { return Status::kUnsupported; }
};

}  // namespace cubreach::hal
