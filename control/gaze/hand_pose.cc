#include "control/gaze/hand_pose.h"

#include <cmath>

#include <Eigen/SVD>

namespace cubreach::control {

RigidFit FitRigidMotion(const std::array<Eigen::Vector3d, kNumMarkers>& p_Hand,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_Root,
                        const std::array<bool, kNumMarkers>& use) {
  RigidFit fit;
  Eigen::Vector3d mean_hand = Eigen::Vector3d::Zero(), mean_root = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (!use[i]) continue;
    mean_hand += p_Hand[i];
    mean_root += p_Root[i];
    ++fit.points;
  }
  if (fit.points < 3) return fit;
  mean_hand /= fit.points;
  mean_root /= fit.points;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (use[i]) covariance += (p_Hand[i] - mean_hand) * (p_Root[i] - mean_root).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  // Collinear points leave the rotation about their line undetermined.
  const Eigen::Vector3d s = svd.singularValues();
  if (!(s(1) > 1e-6 * s(0)) || !std::isfinite(s(0))) return fit;
  Eigen::Matrix3d reflect = Eigen::Matrix3d::Identity();
  reflect(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d R = svd.matrixV() * reflect * svd.matrixU().transpose();
  fit.X_RootHand.linear() = R;
  fit.X_RootHand.translation() = mean_root - R * mean_hand;
  double sum2 = 0.0;
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (use[i]) sum2 += (fit.X_RootHand * p_Hand[i] - p_Root[i]).squaredNorm();
  }
  fit.rms_m = std::sqrt(sum2 / fit.points);
  fit.valid = std::isfinite(fit.rms_m);
  return fit;
}

}  // namespace cubreach::control
