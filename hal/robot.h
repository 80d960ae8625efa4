#pragma once

/// @file
/// A robot as the controller sees it: named joint groups plus stereo cameras, behind one
/// backend (simulator, CAN motor boards, a replayed log, or the fake for unit tests).

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "hal/joint_group.h"
#include "hal/stereo_camera.h"

namespace cubreach::hal {

/// Names of the joint groups cubreach uses.
inline constexpr std::string_view kRightArm = "right_arm";
inline constexpr std::string_view kLeftArm = "left_arm";
inline constexpr std::string_view kHead = "head";
inline constexpr std::string_view kTorso = "torso";

/// What Robot::Configure found.
struct ConfigureResult {
  Status status{Status::kOk};  ///< kOk, or kTimeout when a device was not heard within its bound
  std::string message;         ///< for the log: what was found or is missing; may be empty
};

class Robot {
 public:
  explicit Robot(std::string backend) : backend_(std::move(backend)) {}
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;
  virtual ~Robot() = default;

  /// The backend's registered name ("sim", "can", …).
  const std::string& backend() const { return backend_; }

  /// The group called `name`, or nullptr.
  JointGroup* joint_group(std::string_view name) const;
  std::vector<std::string> joint_group_names() const;
  /// The stereo cameras, or nullptr when this robot has none.
  StereoCamera* cameras() const { return cameras_.get(); }

  void AddJointGroup(std::unique_ptr<JointGroup> group);
  void SetCameras(std::unique_ptr<StereoCamera> cameras) { cameras_ = std::move(cameras); }

  /// Now on the robot's clock [ns] (simulated time for a simulator, CLOCK_MONOTONIC for
  /// hardware). Real-time safe.
  virtual std::int64_t now_ns() const;

  /// Brings communication up before the control loop's first cycle (it blocks: never from the
  /// loop), so that the loop starts on devices heard afresh. The groups are then inactive or
  /// active (hal/lifecycle.h); the caller activates them. A backend with nothing to wait for
  /// returns kOk at once.
  virtual ConfigureResult Configure() { return {}; }

  /// Called once per control cycle after the commands are written. A lock-step simulator
  /// advances its world by `period_ns` here; hardware backends return at once. Real-time safe.
  virtual void Step(std::int64_t period_ns) { (void)period_ns; }

 private:
  std::string backend_;
  std::vector<std::unique_ptr<JointGroup>> groups_;
  std::unique_ptr<StereoCamera> cameras_;
};

}  // namespace cubreach::hal
