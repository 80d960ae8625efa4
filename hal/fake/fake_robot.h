#pragma once

/// @file
/// A fake backend for unit tests of code that uses the HAL: joints follow their commands
/// with simple first-order dynamics in lock-step with Robot::Step, cameras serve frames a
/// test pushes, and faults can be injected. The real backends are `sim` (sim/) and `can`
/// (drivers/icub_can/).

#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hal/backend_registry.h"
#include "hal/joint_group.h"
#include "hal/robot.h"
#include "hal/stereo_camera.h"

namespace cubreach::hal::fake {

struct FakeGroupOptions {
  int num_joints{6};
  double min_position{-1.5};  ///< [rad], every joint
  double max_position{1.5};   ///< [rad]
  double max_velocity{1.0};   ///< [rad/s]
  double time_constant_s{0.02};  ///< first-order lag in kDirect mode
};

struct FakeRobotOptions {
  std::map<std::string, FakeGroupOptions> groups{{"right_arm", {7}}, {"head", {6}}};
  bool cameras{true};
};

class FakeJointGroup final : public JointGroup {
 public:
  FakeJointGroup(std::string name, const FakeGroupOptions& options);

  const std::string& name() const override { return name_; }
  std::span<const std::string> joint_names() const override { return joint_names_; }
  std::span<const JointLimits> limits() const override { return limits_; }
  bool SupportsMode(ControlMode) const override { return true; }
  Status Read(JointState* state) override;
  Status WritePositions(std::span<const double> positions) override;
  Status WriteVelocities(std::span<const double> velocities) override;
  Status SetReferenceVelocities(std::span<const double> velocities) override;
  Status SetControlMode(ControlMode mode) override;
  ControlMode control_mode() const override { return mode_; }
  Status Enable() override;
  Status Disable() override;
  bool enabled() const override { return enabled_; }

  /// Advances the joints by `dt` seconds.
  void Advance(double dt, std::int64_t now_ns);

  // Test controls.
  void InjectFault(std::size_t joint, FaultMask faults) { faults_.at(joint) = faults; }
  void ClearFaults() { faults_.assign(faults_.size(), kNoFault); }
  void SetPositions(std::span<const double> positions);
  const std::vector<double>& last_command() const { return command_; }
  std::size_t commands_written() const { return commands_written_; }

 private:
  std::string name_;
  std::vector<std::string> joint_names_;
  std::vector<JointLimits> limits_;
  double time_constant_s_;
  ControlMode mode_{ControlMode::kIdle};
  bool enabled_{false};
  std::vector<double> position_, velocity_, command_, velocity_command_, reference_velocity_;
  std::vector<FaultMask> faults_;
  std::int64_t stamp_ns_{0};
  std::size_t commands_written_{0};
};

class FakeStereoCamera final : public StereoCamera {
 public:
  explicit FakeStereoCamera(CameraIntrinsics intrinsics = {}) : intrinsics_(intrinsics) {}
  CameraIntrinsics intrinsics(Eye) const override { return intrinsics_; }
  Status Grab(StereoFrame* frame, std::int64_t timeout_ns) override;

  /// Queues a pair; its sequence number is assigned here.
  void Push(StereoFrame frame);
  /// Makes every later Grab fail with kFault, as if the cameras were unplugged.
  void Disconnect() { connected_ = false; }

 private:
  CameraIntrinsics intrinsics_;
  std::mutex mutex_;
  std::deque<StereoFrame> queue_;
  std::uint64_t next_sequence_{1};
  bool connected_{true};
};

/// Fake robot with a simulated clock advanced by Step.
class FakeRobot final : public Robot {
 public:
  explicit FakeRobot(const FakeRobotOptions& options);
  std::int64_t now_ns() const override { return now_ns_; }
  void Step(std::int64_t period_ns) override;
  FakeJointGroup* fake_group(std::string_view name) const;
  FakeStereoCamera* fake_cameras() const;

 private:
  std::vector<FakeJointGroup*> fake_groups_;
  std::int64_t now_ns_{0};
};

/// Registers the backend "fake" with hal::Robots().
void RegisterBackend();

}  // namespace cubreach::hal::fake

namespace cubreach::config {
template <>
struct Schema<hal::fake::FakeGroupOptions> {
  static void Describe(Fields<hal::fake::FakeGroupOptions>* f);
};
template <>
struct Schema<hal::fake::FakeRobotOptions> {
  static void Describe(Fields<hal::fake::FakeRobotOptions>* f);
};
}  // namespace cubreach::config
