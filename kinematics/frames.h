#pragma once

/// @file
/// Where the robot stands in the world, and the iCub's kinematics in one object: hand and
/// camera poses from board joint angles.
///
/// Frames:
///   - root (iKin): origin on the torso-pitch axis midway between the legs, x backwards,
///     y to the robot's right, z up;
///   - world (scenarios, simulator, reports, D3.5): origin on the floor at the centre of the
///     pole that holds the robot, x forward, y to the robot's left, z up;
///   - camera (of each eye): the eye chain's end frame, which already is OpenCV's camera frame:
///     z along the optical axis out of the eye, x to the right of the image, y down the image.
///
/// X_WorldRoot is a half turn about z (x_world = −x_root, y_world = −y_root) and the root
/// origin at p_WorldRoot. The default p_WorldRoot = (−0.026, 0, 0.5976) m is iCub_SIM's (with
/// `elevation off`): its world origin, on the floor, is 0.026 m in front of the root and 0.5976 m
/// below it, and D3.5 used that frame ("centred on the floor plane, at the centre of the pole
/// that sustains the robot"). So a position given in iCub_SIM world coordinates (x left, y up,
/// z forward) is (z, x, y) here.

#include <array>
#include <span>

#include <Eigen/Geometry>

#include "kinematics/dh_chain.h"
#include "kinematics/icub.h"

namespace cubreach::kinematics {

/// Where the root frame is in the world.
struct RobotPlacement {
  /// Root origin in the world [m]: 0.026 m behind the pole's centre, 0.5976 m above the floor.
  Eigen::Vector3d p_WorldRoot{-0.026, 0.0, 0.5976};
};

/// The root frame's pose in the world (a half turn about z, then p_WorldRoot).
Eigen::Isometry3d WorldFromRoot(const RobotPlacement& placement = {});

using TorsoAngles = std::array<double, kTorsoJoints>;  ///< board order: yaw, roll, pitch
using ArmAngles = std::array<double, kArmJoints>;      ///< board order
using HeadAngles = std::array<double, kHeadJoints>;    ///< board order

/// Every iCub chain cubreach uses, and the world placement. Copyable; const queries are
/// allocation-free and thread-safe.
class IcubKinematics {
 public:
  struct Versions {
    HardwareVersion arm{2, 0};   ///< arms and torso
    HardwareVersion head{2, 0};  ///< eye and head-centre chains
  };

  IcubKinematics() : IcubKinematics(Versions{}, RobotPlacement{}) {}
  IcubKinematics(const Versions& versions, const RobotPlacement& placement);

  const Versions& versions() const { return versions_; }
  const DhChain& arm(Side side) const { return side == Side::kLeft ? left_arm_ : right_arm_; }
  const DhChain& torso() const { return torso_; }
  const DhChain& eye(Side side) const { return side == Side::kLeft ? left_eye_ : right_eye_; }
  const DhChain& head_centre() const { return head_centre_; }
  const Eigen::Isometry3d& X_WorldRoot() const { return X_WorldRoot_; }
  const Eigen::Isometry3d& X_RootWorld() const { return X_RootWorld_; }

  /// Hand (arm end) frame in the root frame.
  Eigen::Isometry3d X_RootHand(Side side, std::span<const double, kTorsoJoints> torso,
                               std::span<const double, kArmJoints> arm) const;
  Eigen::Isometry3d X_WorldHand(Side side, std::span<const double, kTorsoJoints> torso,
                                std::span<const double, kArmJoints> arm) const {
    return X_WorldRoot_ * X_RootHand(side, torso, arm);
  }
  /// Camera frame of `eye` in the root frame.
  Eigen::Isometry3d X_RootCamera(Side eye, std::span<const double, kTorsoJoints> torso,
                                 std::span<const double, kHeadJoints> head) const;
  Eigen::Isometry3d X_WorldCamera(Side eye, std::span<const double, kTorsoJoints> torso,
                                  std::span<const double, kHeadJoints> head) const {
    return X_WorldRoot_ * X_RootCamera(eye, torso, head);
  }

 private:
  Versions versions_;
  DhChain right_arm_, left_arm_, torso_, left_eye_, right_eye_, head_centre_;
  Eigen::Isometry3d X_WorldRoot_, X_RootWorld_;
};

}  // namespace cubreach::kinematics
