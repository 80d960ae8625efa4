#include "kinematics/frames.h"

namespace cubreach::kinematics {

Eigen::Isometry3d WorldFromRoot(const RobotPlacement& placement) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::Vector3d(-1.0, -1.0, 1.0).asDiagonal();
  X.translation() = placement.p_WorldRoot;
  return X;
}

IcubKinematics::IcubKinematics(const Versions& versions, const RobotPlacement& placement)
    : versions_(versions),
      right_arm_(MakeArm(Side::kRight, versions.arm)),
      left_arm_(MakeArm(Side::kLeft, versions.arm)),
      torso_(MakeTorso(versions.arm)),
      left_eye_(MakeEye(Side::kLeft, versions.head)),
      right_eye_(MakeEye(Side::kRight, versions.head)),
      head_centre_(MakeHeadCenter(versions.head)),
      X_WorldRoot_(WorldFromRoot(placement)),
      X_RootWorld_(X_WorldRoot_.inverse()) {}

Eigen::Isometry3d IcubKinematics::X_RootHand(Side side, std::span<const double, kTorsoJoints> torso,
                                             std::span<const double, kArmJoints> arm) const {
  std::array<double, kArmChainLinks> q{};
  ArmChainAngles(torso, arm, q);
  return this->arm(side).EndPose(q);
}

Eigen::Isometry3d IcubKinematics::X_RootCamera(Side eye,
                                               std::span<const double, kTorsoJoints> torso,
                                               std::span<const double, kHeadJoints> head) const {
  std::array<double, kEyeChainLinks> q{};
  EyeChainAngles(eye, torso, head, q);
  return this->eye(eye).EndPose(q);
}

}  // namespace cubreach::kinematics
