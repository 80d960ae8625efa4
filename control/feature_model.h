#pragma once

/// @file
/// The seam between what predicts the hand's image features and what uses them (the servo,
/// the estimator, the babbling checks): a feature model maps the six modelled arm joints to
/// the image coordinates of the five hand markers in both eyes, with the Jacobian.
///
/// Implementations: the learned ANFIS forward model (control/forward_model.h) and, for tests
/// and benchmarks only, an oracle built from the exact kinematics (control/oracle_model.h).

#include <array>
#include <string_view>

#include <Eigen/Core>

namespace cubreach::control {

/// Hand markers tracked (D3.5: "a total of five feature points").
inline constexpr int kNumMarkers = 5;
/// Joints the forward model takes: q0..q5 = the first six arm joints in board order
/// (shoulder pitch, roll, yaw, elbow, wrist pronosupination, wrist pitch); the seventh (wrist
/// yaw) is held fixed while babbling and reaching.
inline constexpr int kNumModelJoints = 6;
/// Per marker: u_L, v_L, u_R, v_R [px].
inline constexpr int kFeaturesPerMarker = 4;
inline constexpr int kNumFeatures = kNumMarkers * kFeaturesPerMarker;

enum Feature : int { kUL = 0, kVL = 1, kUR = 2, kVR = 3 };

/// Row of feature `f` of marker `m` in a FeatureVector / FeatureJacobian.
constexpr int FeatureIndex(int marker, int f) { return marker * kFeaturesPerMarker + f; }

using JointVector = Eigen::Matrix<double, kNumModelJoints, 1>;
using FeatureVector = Eigen::Matrix<double, kNumFeatures, 1>;
using FeatureJacobian = Eigen::Matrix<double, kNumFeatures, kNumModelJoints>;  ///< ∂s/∂q [px/rad]

/// Not copyable through this interface. Predict is called from the real-time loop: it must
/// not allocate, lock, block or throw. One thread at a time (implementations may keep scratch
/// space inside).
class FeatureModel {
 public:
  FeatureModel() = default;
  FeatureModel(const FeatureModel&) = delete;
  FeatureModel& operator=(const FeatureModel&) = delete;
  virtual ~FeatureModel() = default;

  virtual std::string_view name() const = 0;

  /// s(q) and, when `jacobian` is not null, ∂s/∂q, for joint angles `q` [rad].
  virtual void Predict(const JointVector& q, FeatureVector* features,
                       FeatureJacobian* jacobian) = 0;

  /// Predict from now on for the eyes at head posture `head` (board order [rad]). Returns
  /// false when the model cannot (it knows one head posture only, and `head` is not it); it
  /// then predicts for the posture it knows. Real-time safe.
  virtual bool SetHead(const std::array<double, 6>& head) noexcept {
    static_cast<void>(head);
    return false;
  }
};

}  // namespace cubreach::control
