#pragma once

/// @file
/// The `sim` HAL backend: hal::JointGroup (right_arm, head, torso, and left_arm when
/// simulated) and hal::StereoCamera over a sim::Simulation in the same process.
///
/// Lock-step (the default): each Robot::Step(period) advances the physics by `period`, so the
/// controller and the world move together, as fast as the machine allows, deterministically.
/// Paced (`paced: true`): the world runs on its own thread in step with the wall clock and
/// Robot::Step does nothing — the same joint groups then work from any client thread, which is
/// how the virtual CAN boards (drivers/) sit in front of the world. Robot::now_ns() is the
/// simulated time in both.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "hal/backend_registry.h"
#include "hal/joint_group.h"
#include "hal/robot.h"
#include "hal/stereo_camera.h"
#include "sim/simulation.h"

namespace cubreach::sim {

/// Options of the `sim` backend (`robot: {backend: sim, options: {...}}`).
struct SimBackendOptions {
  /// Scenario file; empty = the built-in defaults (those of config/scenarios/default.yaml).
  std::filesystem::path scenario{};
  bool paced{false};             ///< run on a thread paced to the wall clock
  double real_time_factor{1.0};  ///< when paced
  bool render{true};             ///< render the eye cameras
  bool render_thread{false};     ///< in lock-step, render beside the physics (every frame)
};

/// One joint group of the simulated robot. Not copyable. Real-time safe as hal::JointGroup
/// requires: Read and Write* touch only lock-free mailboxes and a fixed-size command.
///
/// Lifecycle (hal/lifecycle.h): active while enabled; a read that finds the simulation
/// unhealthy (its world thread stopped) puts the group in error, and a healthy one after that
/// only in inactive. While inactive, commands are refused and a mode other than idle is only
/// recorded; Activate publishes it with the set-points at the measured positions.
class SimJointGroup final : public hal::JointGroup {
 public:
  SimJointGroup(std::shared_ptr<Simulation> simulation, std::size_t group);

  const std::string& name() const override { return info_.name; }
  std::span<const std::string> joint_names() const override { return info_.joint_names; }
  std::span<const hal::JointLimits> limits() const override { return info_.limits; }
  bool SupportsMode(hal::ControlMode mode) const override;
  hal::Status Read(hal::JointState* state) override;
  hal::Status WritePositions(std::span<const double> positions) override;
  hal::Status WriteVelocities(std::span<const double> velocities) override;
  hal::Status SetReferenceVelocities(std::span<const double> velocities) override;
  hal::Status SetControlMode(hal::ControlMode mode) override;
  hal::ControlMode control_mode() const override { return command_.mode; }
  hal::Status Enable() override;
  hal::Status Disable() override;
  bool enabled() const override { return command_.enabled; }
  hal::Lifecycle lifecycle() const override { return lifecycle_; }
  hal::Status Activate() override;
  hal::Status Deactivate() override;

  /// True when every position-mode move has arrived (as the boards' motion-done flag).
  bool motion_done();

 private:
  void Publish() { simulation_->WriteCommand(group_, command_); }

  std::shared_ptr<Simulation> simulation_;
  std::size_t group_;
  GroupInfo info_;
  GroupCommand command_;
  GroupState state_;
  hal::Lifecycle lifecycle_;
};

/// The eyes. Grab waits for the next rendered pair (simulated capture time stamps).
class SimStereoCamera final : public hal::StereoCamera {
 public:
  explicit SimStereoCamera(std::shared_ptr<Simulation> simulation);
  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override;
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override;
  /// Grab, with the ground truth of the pair's instant.
  hal::Status GrabWithTruth(hal::StereoFrame* frame, GroundTruth* truth, std::int64_t timeout_ns);

 private:
  std::shared_ptr<Simulation> simulation_;
};

/// The simulated robot.
class SimRobot final : public hal::Robot {
 public:
  explicit SimRobot(std::shared_ptr<Simulation> simulation);
  ~SimRobot() override;

  std::int64_t now_ns() const override { return simulation_->now_ns(); }
  /// Lock-step: advances the world by `period_ns`. Paced: returns at once.
  void Step(std::int64_t period_ns) override { simulation_->Advance(period_ns); }

  Simulation& simulation() const { return *simulation_; }
  std::shared_ptr<Simulation> shared_simulation() const { return simulation_; }
  SimStereoCamera* sim_cameras() const { return sim_cameras_; }

 private:
  std::shared_ptr<Simulation> simulation_;
  SimStereoCamera* sim_cameras_{nullptr};
};

/// Creates the backend from its options (loads the scenario; config::ConfigError for a bad one).
std::unique_ptr<SimRobot> MakeSimRobot(const SimBackendOptions& options);
/// The robot over an existing simulation (e.g. one the caller runs paced).
std::unique_ptr<SimRobot> MakeSimRobot(std::shared_ptr<Simulation> simulation);

/// Registers the backend "sim" with hal::Robots().
void RegisterBackend();

}  // namespace cubreach::sim

namespace cubreach::config {
template <>
struct Schema<sim::SimBackendOptions> {
  static void Describe(Fields<sim::SimBackendOptions>* f);
};
}  // namespace cubreach::config
