#pragma once

/// @file
/// A conservative volume of the iCub's arm and body, from the same geometry the simulator
/// builds its covers with (sim/robot_model.cc uses these constants), for checking a posture
/// before it is commanded (control/safety/workspace_guard.h). The arm is three capsules
/// (upper arm, forearm, and two for the hand with its markers); the body is two boxes (the chest,
/// the head). Everything here is in the root frame and real-time safe (no allocation, no
/// exception).

#include <array>
#include <span>

#include <Eigen/Geometry>

#include "kinematics/frames.h"

namespace cubreach::kinematics {

/// The covers' sizes [m], in the frames the simulator gives them.
struct BodyGeometry {
  static constexpr double kUpperArmRadius = 0.028;  ///< along the shoulder-yaw axis to the elbow
  static constexpr double kForearmRadius = 0.024;   ///< along the pronosupination axis
  /// The hand with its fingers and markers, as two capsules side by side in the hand frame
  /// (x towards the fingers, y across the palm; the hand's body lies on −z of the right hand's
  /// frame and on +z of the left's): one flat-ish hand is covered far tighter by two thin
  /// capsules than by one fat one.
  static constexpr double kHandBackX = -0.05;
  static constexpr double kHandFrontX = 0.09;
  static constexpr double kHandAxisY = 0.015;   ///< the two axes at ±this
  static constexpr double kHandAxisZ = -0.025;  ///< right hand; the left hand's is +0.025
  static constexpr double kHandRadius = 0.036;
  /// The chest box in the root frame at zero torso angles (it moves with the torso's last link).
  static constexpr std::array<double, 3> kChestMin{-0.075, -0.08, 0.045};
  static constexpr std::array<double, 3> kChestMax{0.06, 0.08, 0.2};
  /// The head box in the root frame at zero torso and neck angles (it moves with the neck yaw
  /// link of the eye chains).
  static constexpr std::array<double, 3> kHeadMin{-0.045, -0.065, 0.27};
  static constexpr std::array<double, 3> kHeadMax{0.07, 0.065, 0.42};
};

/// A segment with a radius.
struct Capsule {
  Eigen::Vector3d a{Eigen::Vector3d::Zero()};
  Eigen::Vector3d b{Eigen::Vector3d::Zero()};
  double radius{0.0};
};

/// A box: its pose (the box's frame at its centre) and half extents.
struct OrientedBox {
  Eigen::Isometry3d X_RootBox{Eigen::Isometry3d::Identity()};
  Eigen::Vector3d half_extents{Eigen::Vector3d::Zero()};
};

/// An axis-aligned box of the root frame from its corners.
OrientedBox BoxBetween(const Eigen::Vector3d& min, const Eigen::Vector3d& max);

/// The distance from `capsule`'s surface to `box` [m]; 0 when they touch or overlap. Exact to
/// ~10 µm: the distance of a segment's point to a convex set is convex along the segment.
double Distance(const Capsule& capsule, const OrientedBox& box) noexcept;

enum class ArmPart : int { kUpperArm = 0, kForearm = 1, kHand = 2 };
const char* ToString(ArmPart part);
inline constexpr int kNumArmCapsules = 4;
/// The part each of ArmVolume's capsules covers.
inline constexpr std::array<ArmPart, kNumArmCapsules> kArmCapsuleParts{
    ArmPart::kUpperArm, ArmPart::kForearm, ArmPart::kHand, ArmPart::kHand};

/// The arm's capsules at a posture (torso and arm board angles), root frame.
std::array<Capsule, kNumArmCapsules> ArmVolume(const IcubKinematics& kin, Side side,
                                               std::span<const double, kTorsoJoints> torso,
                                               std::span<const double, kArmJoints> arm) noexcept;

/// The chest at the torso's angles, root frame.
OrientedBox ChestVolume(const IcubKinematics& kin,
                        std::span<const double, kTorsoJoints> torso) noexcept;
/// The head at the torso's and head's angles (the eyes' own joints do not move it), root frame.
OrientedBox HeadVolume(const IcubKinematics& kin, std::span<const double, kTorsoJoints> torso,
                       std::span<const double, kHeadJoints> head) noexcept;

}  // namespace cubreach::kinematics
