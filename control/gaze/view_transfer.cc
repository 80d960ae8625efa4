#include "control/gaze/view_transfer.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "kinematics/camera.h"

namespace cubreach::control {

namespace {

// ∂(u_L, v_L, u_R, v_R)/∂p_Root at p (4 × 3); false when p is behind an eye.
bool StereoProjectionJacobian(const StereoRig& rig, const Eigen::Vector3d& p_Root,
                              Eigen::Matrix<double, 4, 3>* J, StereoFeatures* s) {
  for (int eye = 0; eye < 2; ++eye) {
    const auto e = static_cast<std::size_t>(eye);
    const Eigen::Vector3d p_Camera = rig.X_CameraRoot[e] * p_Root;
    Eigen::Vector2d uv;
    if (!kinematics::Project(rig.intrinsics, p_Camera, &uv)) return false;
    if (s != nullptr) s->segment<2>(2 * eye) = uv;
    if (J != nullptr) {
      J->block<2, 3>(2 * eye, 0) =
          kinematics::ProjectionJacobian(rig.intrinsics, p_Camera) * rig.X_CameraRoot[e].linear();
    }
  }
  return true;
}

}  // namespace

bool TransferView(const StereoRig& from, const StereoRig& to, const StereoFeatures& from_features,
                  StereoFeatures* to_features, Eigen::Matrix4d* d_to_d_from) {
  const StereoPoint seen{Eigen::Vector2d(from_features[0], from_features[1]),
                         Eigen::Vector2d(from_features[2], from_features[3])};
  const Triangulation t = Triangulate(from, seen);
  if (!t.valid) return false;
  StereoFeatures s_to;
  Eigen::Matrix<double, 4, 3> P_to;
  if (!StereoProjectionJacobian(to, t.p_Root, d_to_d_from != nullptr ? &P_to : nullptr, &s_to)) {
    return false;
  }
  if (d_to_d_from != nullptr) {
    Eigen::Matrix<double, 4, 3> P_from;
    if (!StereoProjectionJacobian(from, t.p_Root, &P_from, nullptr)) return false;
    // dp = (P_fromᵀ P_from)⁻¹ P_fromᵀ ds_from: the Gauss–Newton step of the triangulation.
    const Eigen::Matrix3d normal = P_from.transpose() * P_from;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(normal);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::Matrix<double, 3, 4> dp_ds = ldlt.solve(P_from.transpose());
    *d_to_d_from = P_to * dp_ds;
  }
  *to_features = s_to;
  return true;
}

}  // namespace cubreach::control
