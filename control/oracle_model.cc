#include "control/oracle_model.h"

#include <limits>

#include "kinematics/camera.h"
#include "kinematics/icub.h"

namespace cubreach::control {

namespace kin = cubreach::kinematics;

OracleModel::OracleModel(const kin::IcubKinematics& kinematics, const OracleModelConfig& config)
    : kinematics_(kinematics),
      config_(config),
      rig_(StereoRig::FromHead(kinematics, config.torso, config.head, config.intrinsics)) {}

std::array<double, kin::kArmJoints> OracleModel::BoardAngles(const JointVector& q) const {
  std::array<double, kin::kArmJoints> arm{};
  for (int i = 0; i < kNumModelJoints; ++i) arm[static_cast<std::size_t>(i)] = q(i);
  arm[kNumModelJoints] = config_.wrist_yaw;
  return arm;
}

bool OracleModel::SetHead(const std::array<double, 6>& head) noexcept {
  config_.head = head;
  rig_ = StereoRig::FromHead(kinematics_, config_.torso, config_.head, config_.intrinsics);
  return true;
}

void OracleModel::Predict(const JointVector& q, FeatureVector* features,
                          FeatureJacobian* jacobian) {
  const std::array<double, kin::kArmJoints> arm = BoardAngles(q);
  std::array<double, kin::kArmChainLinks> chain_q{};
  kin::ArmChainAngles(config_.torso, arm, chain_q);
  const kin::DhChain& chain = kinematics_.arm(config_.arm);
  kin::ImageJacobian J;
  Eigen::Vector2d uv;
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int eye = 0; eye < 2; ++eye) {
      const int row = FeatureIndex(m, 2 * eye);
      const bool ok = kin::ChainPointImageJacobian(
          chain, chain_q, config_.p_HandMarker[static_cast<std::size_t>(m)], chain.num_links(),
          rig_.X_CameraRoot[static_cast<std::size_t>(eye)], config_.intrinsics, &uv, &J);
      if (!ok) {
        // Behind the eye: no image position exists. NaN tells every user so.
        features->segment<2>(row).setConstant(std::numeric_limits<double>::quiet_NaN());
        if (jacobian != nullptr) jacobian->block<2, kNumModelJoints>(row, 0).setZero();
        continue;
      }
      features->segment<2>(row) = uv;
      if (jacobian != nullptr) {
        // Chain links 3 … 8 are arm board joints 0 … 5.
        jacobian->block<2, kNumModelJoints>(row, 0) =
            J.block<2, kNumModelJoints>(0, kin::kFirstArmLink);
      }
    }
  }
}

void OracleModel::MarkerPositions(const JointVector& q,
                                  std::array<Eigen::Vector3d, kNumMarkers>* p_Root) const {
  const Eigen::Isometry3d X_RootHand =
      kinematics_.X_RootHand(config_.arm, config_.torso, BoardAngles(q));
  for (int m = 0; m < kNumMarkers; ++m) {
    (*p_Root)[static_cast<std::size_t>(m)] =
        X_RootHand * config_.p_HandMarker[static_cast<std::size_t>(m)];
  }
}

bool OracleModel::ProjectHandPoint(const JointVector& q, const Eigen::Vector3d& p_Hand,
                                   Eigen::Vector4d* uv) const {
  const Eigen::Isometry3d X_RootHand =
      kinematics_.X_RootHand(config_.arm, config_.torso, BoardAngles(q));
  StereoPoint s;
  if (!rig_.ProjectBoth(X_RootHand * p_Hand, &s)) return false;
  *uv << s[0], s[1];
  return true;
}

}  // namespace cubreach::control
