#pragma once

/// @file
/// The hand's pose from the markers both eyes see: each is triangulated, and the rigid motion
/// that best carries the markers' known hand-frame positions onto those points (Kabsch's
/// least squares, by SVD) is the hand's pose. A marker the eyes cannot see (the palm, turned
/// to the table over the ball) is then located from the others.
///
/// Real-time safe: fixed-size Eigen, no allocation, no exception.

#include <array>

#include <Eigen/Geometry>

#include "control/feature_model.h"

namespace cubreach::control {

struct RigidFit {
  bool valid{false};
  Eigen::Isometry3d X_RootHand{Eigen::Isometry3d::Identity()};
  double rms_m{0.0};  ///< RMS distance of the fitted points from their measured positions
  int points{0};      ///< how many were used
};

/// The rigid motion X minimising Σ ‖X·p_Hand[i] − p_Root[i]‖² over the points with `use[i]`;
/// invalid with fewer than three, or when they are (nearly) collinear.
RigidFit FitRigidMotion(const std::array<Eigen::Vector3d, kNumMarkers>& p_Hand,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_Root,
                        const std::array<bool, kNumMarkers>& use);

}  // namespace cubreach::control
