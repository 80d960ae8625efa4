#include "control/gaze/stereo_rig.h"

#include <cmath>

#include <Eigen/Eigenvalues>

#include "kinematics/camera.h"
#include "kinematics/icub.h"

namespace cubreach::control {

namespace kin = cubreach::kinematics;

StereoRig StereoRig::FromHead(const kin::IcubKinematics& kinematics,
                              std::span<const double, kin::kTorsoJoints> torso,
                              std::span<const double, kin::kHeadJoints> head,
                              const hal::CameraIntrinsics& intrinsics) {
  StereoRig rig;
  for (int e = 0; e < 2; ++e) {
    const auto side = e == 0 ? kin::Side::kLeft : kin::Side::kRight;
    rig.X_RootCamera[static_cast<std::size_t>(e)] = kinematics.X_RootCamera(side, torso, head);
    rig.X_CameraRoot[static_cast<std::size_t>(e)] =
        rig.X_RootCamera[static_cast<std::size_t>(e)].inverse();
  }
  rig.intrinsics = intrinsics;
  return rig;
}

bool StereoRig::Project(const Eigen::Vector3d& p_Root, int eye, Eigen::Vector2d* uv) const {
  return kin::Project(intrinsics, X_CameraRoot[static_cast<std::size_t>(eye)] * p_Root, uv);
}

bool StereoRig::ProjectBoth(const Eigen::Vector3d& p_Root, StereoPoint* uv) const {
  Eigen::Vector2d l, r;
  if (!Project(p_Root, 0, &l) || !Project(p_Root, 1, &r)) return false;
  (*uv)[0] = l;
  (*uv)[1] = r;
  return true;
}

namespace {

// The viewing ray of pixel `uv` in the root frame: unit direction.
Eigen::Vector3d RayDirection(const StereoRig& rig, int eye, const Eigen::Vector2d& uv) {
  const hal::CameraIntrinsics& k = rig.intrinsics;
  const Eigen::Vector3d d_cam((uv.x() - k.cx) / k.fx, (uv.y() - k.cy) / k.fy, 1.0);
  return (rig.X_RootCamera[static_cast<std::size_t>(eye)].linear() * d_cam).normalized();
}

}  // namespace

Triangulation Triangulate(const StereoRig& rig, const StereoPoint& uv) {
  Triangulation t;
  for (const auto& p : uv) {
    if (!p.allFinite()) return t;
  }
  const Eigen::Vector3d o0 = rig.X_RootCamera[0].translation();
  const Eigen::Vector3d o1 = rig.X_RootCamera[1].translation();
  const Eigen::Vector3d d0 = RayDirection(rig, 0, uv[0]);
  const Eigen::Vector3d d1 = RayDirection(rig, 1, uv[1]);
  // Closest points o0 + s d0 and o1 + u d1.
  const Eigen::Vector3d w = o0 - o1;
  const double b = d0.dot(d1);
  const double d = d0.dot(w);
  const double e = d1.dot(w);
  const double den = 1.0 - b * b;
  if (den < 1e-10) return t;  // parallel rays
  const double s = (b * e - d) / den;
  const double u = (e - b * d) / den;
  if (s <= 0.0 || u <= 0.0) return t;  // the rays meet behind an eye
  Eigen::Vector3d p = 0.5 * ((o0 + s * d0) + (o1 + u * d1));

  // Gauss–Newton on the four reprojection residuals.
  Eigen::Matrix<double, 4, 1> r;
  Eigen::Matrix<double, 4, 3> J;
  auto residuals = [&](const Eigen::Vector3d& x, bool with_jacobian) {
    for (int eye = 0; eye < 2; ++eye) {
      const auto ei = static_cast<std::size_t>(eye);
      const Eigen::Vector3d pc = rig.X_CameraRoot[ei] * x;
      if (pc.z() <= 1e-6) return false;
      Eigen::Vector2d proj;
      kin::Project(rig.intrinsics, pc, &proj);
      r.segment<2>(2 * eye) = proj - uv[ei];
      if (with_jacobian) {
        J.block<2, 3>(2 * eye, 0) =
            kin::ProjectionJacobian(rig.intrinsics, pc) * rig.X_CameraRoot[ei].linear();
      }
    }
    return true;
  };
  for (int it = 0; it < 10; ++it) {
    if (!residuals(p, true)) return t;
    const Eigen::Matrix3d H = J.transpose() * J;
    const Eigen::Vector3d g = J.transpose() * r;
    const Eigen::Vector3d step = H.ldlt().solve(-g);
    if (!step.allFinite()) break;
    p += step;
    if (step.norm() < 1e-9) break;
  }
  if (!residuals(p, false)) return t;
  t.valid = p.allFinite();
  t.p_Root = p;
  t.reprojection_rms_px = std::sqrt(r.squaredNorm() / 4.0);
  t.range_m = (p - 0.5 * (o0 + o1)).norm();
  return t;
}

bool SphereCentreImage(const hal::CameraIntrinsics& k, const Eigen::Vector2d& c,
                       double semi_major_px, double semi_minor_px, double angle,
                       Eigen::Vector2d* uv, double* angular_radius_rad) {
  if (!(semi_major_px > 0.5) || !(semi_minor_px > 0.5) || !c.allFinite() ||
      !std::isfinite(angle)) {
    return false;
  }
  // Conic of the ellipse in pixels: (x − c)ᵀ M (x − c) = 1.
  const double ca = std::cos(angle), sa = std::sin(angle);
  Eigen::Matrix2d R;
  R << ca, -sa, sa, ca;
  const Eigen::Matrix2d M =
      R *
      Eigen::Vector2d(1.0 / (semi_major_px * semi_major_px), 1.0 / (semi_minor_px * semi_minor_px))
          .asDiagonal() *
      R.transpose();
  Eigen::Matrix3d C;
  C.topLeftCorner<2, 2>() = M;
  C.topRightCorner<2, 1>() = -M * c;
  C.bottomLeftCorner<1, 2>() = (-M * c).transpose();
  C(2, 2) = c.dot(M * c) - 1.0;
  // The cone in normalised camera coordinates: x_px = K n.
  Eigen::Matrix3d K;
  K << k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0;
  const Eigen::Matrix3d Q = K.transpose() * C * K;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Q);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::Vector3d lambda = eig.eigenvalues();  // ascending
  // Two eigenvalues share a sign, the third (the axis) has the other.
  int axis = -1;
  if (lambda(0) < 0.0 && lambda(1) > 0.0 && lambda(2) > 0.0) axis = 0;
  if (lambda(0) < 0.0 && lambda(1) < 0.0 && lambda(2) > 0.0) axis = 2;
  if (axis < 0) return false;
  Eigen::Vector3d d = eig.eigenvectors().col(axis);
  if (d.z() < 0.0) d = -d;
  if (d.z() < 1e-6) return false;
  (*uv) << k.fx * d.x() / d.z() + k.cx, k.fy * d.y() / d.z() + k.cy;
  if (angular_radius_rad != nullptr) {
    // Q ∝ cos²α I − d dᵀ: the axis eigenvalue is cos²α − 1, the others cos²α.
    const double other = axis == 0 ? 0.5 * (lambda(1) + lambda(2)) : 0.5 * (lambda(0) + lambda(1));
    const double tan2 = std::abs(lambda(axis) / other);
    *angular_radius_rad = std::atan(std::sqrt(tan2));
  }
  return uv->allFinite();
}

bool HeadImageJacobian(const kin::IcubKinematics& kinematics,
                       std::span<const double, kin::kTorsoJoints> torso,
                       std::span<const double, kin::kHeadJoints> head, int eye,
                       const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_Root,
                       Eigen::Vector2d* uv, Eigen::Matrix<double, 2, kin::kHeadJoints>* J) {
  const auto side = eye == 0 ? kin::Side::kLeft : kin::Side::kRight;
  const kin::DhChain& chain = kinematics.eye(side);
  std::array<double, kin::kEyeChainLinks> q{};
  kin::EyeChainAngles(side, torso, head, q);
  std::array<Eigen::Isometry3d, kin::kEyeChainLinks + 2> frames;
  if (!chain.AllFramePoses(q, frames)) return false;
  const Eigen::Isometry3d& X_RootCamera = frames[kin::kEyeChainLinks + 1];
  const Eigen::Matrix3d R_CameraRoot = X_RootCamera.linear().transpose();
  const Eigen::Vector3d p_Camera = R_CameraRoot * (p_Root - X_RootCamera.translation());
  if (!kin::Project(k, p_Camera, uv)) return false;
  const Eigen::Matrix<double, 2, 3> P = kin::ProjectionJacobian(k, p_Camera);
  // Per chain link (3 … 7) the image velocity per unit joint rate.
  std::array<Eigen::Vector2d, kin::kEyeChainLinks> link_column{};
  for (int link = kin::kFirstArmLink; link < kin::kEyeChainLinks; ++link) {
    const Eigen::Isometry3d& F = frames[static_cast<std::size_t>(link)];  // frame link − 1
    const Eigen::Vector3d z = F.linear().col(2);
    const Eigen::Vector3d a = F.translation();
    link_column[static_cast<std::size_t>(link)] = P * (-R_CameraRoot * z.cross(p_Root - a));
  }
  // Board joints: neck pitch, roll, yaw, tilt → links 3 … 6; version and vergence → eye pan
  // (link 7) with factors 1 and ±½ (kinematics::EyePan).
  for (int j = 0; j < 4; ++j) J->col(j) = link_column[static_cast<std::size_t>(3 + j)];
  J->col(kin::kEyesVersion) = link_column[7];
  J->col(kin::kEyesVergence) = (eye == 0 ? 0.5 : -0.5) * link_column[7];
  return true;
}

}  // namespace cubreach::control
