#pragma once

/// @file
/// The oracle feature model: the exact image features of the five hand markers and their
/// Jacobian, from the robot's own kinematics (the DH chains), the markers' positions in the
/// hand frame, the fixed head pose and the camera intrinsics. For tests and benchmarks only —
/// the point of cubreach is that the robot learns this map (control/forward_model.h); the
/// oracle is what the learned model and the Broyden-only servo are compared with.

#include <array>
#include <string_view>

#include <Eigen/Core>

#include "control/feature_model.h"
#include "control/gaze/stereo_rig.h"
#include "kinematics/frames.h"

namespace cubreach::control {

/// Everything the oracle needs besides the kinematics.
struct OracleModelConfig {
  kinematics::Side arm{kinematics::Side::kRight};
  std::array<double, kinematics::kTorsoJoints> torso{};  ///< board order [rad], held fixed
  double wrist_yaw{0.0};  ///< arm board joint 6 [rad], held fixed
  std::array<double, kinematics::kHeadJoints> head{};  ///< the head pose [rad] (SetHead moves it)
  hal::CameraIntrinsics intrinsics{};
  /// The markers in the hand frame [m], in FeatureModel marker order.
  std::array<Eigen::Vector3d, kNumMarkers> p_HandMarker{};
};

/// Not copyable (FeatureModel). Predict is real-time safe.
class OracleModel final : public FeatureModel {
 public:
  OracleModel(const kinematics::IcubKinematics& kinematics, const OracleModelConfig& config);

  std::string_view name() const override { return "oracle"; }
  void Predict(const JointVector& q, FeatureVector* features, FeatureJacobian* jacobian) override;
  /// The eyes move to `head` (config().head follows). Real-time safe.
  bool SetHead(const std::array<double, 6>& head) noexcept override;

  const OracleModelConfig& config() const { return config_; }
  /// The cameras at the fixed head pose.
  const StereoRig& rig() const { return rig_; }
  /// The markers' root-frame positions at joints `q`.
  void MarkerPositions(const JointVector& q, std::array<Eigen::Vector3d, kNumMarkers>* p_Root) const;

  /// Features of an arbitrary point fixed in the hand frame (e.g. a target pose made from a
  /// hand pose), at joints `q`; false when it is behind an eye.
  bool ProjectHandPoint(const JointVector& q, const Eigen::Vector3d& p_Hand,
                        Eigen::Vector4d* uv) const;

  /// Joints q (the six modelled ones) as the full board vector (7), wrist yaw filled in.
  std::array<double, kinematics::kArmJoints> BoardAngles(const JointVector& q) const;

 private:
  kinematics::IcubKinematics kinematics_;
  OracleModelConfig config_;
  StereoRig rig_;
};

}  // namespace cubreach::control
