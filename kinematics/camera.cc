#include "kinematics/camera.h"

#include <cmath>
#include <numbers>

#include <Eigen/Eigenvalues>

namespace cubreach::kinematics {

namespace {
constexpr double kMinDepth = 1e-9;
}

bool Project(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_camera, Eigen::Vector2d* uv) {
  if (!(p_camera.z() > kMinDepth)) return false;
  (*uv) << k.fx * p_camera.x() / p_camera.z() + k.cx, k.fy * p_camera.y() / p_camera.z() + k.cy;
  return true;
}

Eigen::Matrix<double, 2, 3> ProjectionJacobian(const hal::CameraIntrinsics& k,
                                               const Eigen::Vector3d& p_camera) {
  const double iz = 1.0 / p_camera.z();
  Eigen::Matrix<double, 2, 3> J;
  J << k.fx * iz, 0.0, -k.fx * p_camera.x() * iz * iz,  //
      0.0, k.fy * iz, -k.fy * p_camera.y() * iz * iz;
  return J;
}

bool InImage(const hal::CameraIntrinsics& k, const Eigen::Vector2d& uv) {
  return uv.x() >= -0.5 && uv.x() < k.width - 0.5 && uv.y() >= -0.5 && uv.y() < k.height - 0.5;
}

bool ChainPointImageJacobian(const DhChain& chain, std::span<const double> q,
                             const Eigen::Vector3d& p_frame, int frame,
                             const Eigen::Isometry3d& X_CameraRoot, const hal::CameraIntrinsics& k,
                             Eigen::Vector2d* uv, ImageJacobian* J) {
  if (frame < 0 || frame > chain.num_links()) return false;
  PositionJacobian Jp;
  if (!chain.PointJacobian(q, p_frame, frame, &Jp)) return false;
  // FramePose checks sizes already done by PointJacobian; recompute the point itself.
  std::array<Eigen::Isometry3d, kMaxLinks + 2> storage;
  const std::span<Eigen::Isometry3d> frames(storage.data(), q.size() + 2);
  chain.AllFramePoses(q, frames);
  const Eigen::Vector3d p_root = frames[static_cast<std::size_t>(frame) + 1] * p_frame;
  const Eigen::Vector3d p_camera = X_CameraRoot * p_root;
  if (!Project(k, p_camera, uv)) return false;
  *J = ProjectionJacobian(k, p_camera) * X_CameraRoot.linear() * Jp;
  return true;
}

bool ProjectSphere(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_camera, double radius,
                   ImageEllipse* ellipse) {
  if (!(radius > 0.0) || !(p_camera.z() > radius)) return false;
  // Rays d through the image point (x, y, 1) (normalised coordinates) touch or cross the sphere
  // when (d·c)² ≥ |d|² (|c|² − r²): the cone dᵀ M d = 0, M = c cᵀ − (|c|² − r²) I, bounds it.
  const Eigen::Vector3d& c = p_camera;
  const Eigen::Matrix3d M =
      c * c.transpose() - (c.squaredNorm() - radius * radius) * Eigen::Matrix3d::Identity();
  // Into pixels: x = K⁻¹ u, so the conic in pixel coordinates is K⁻ᵀ M K⁻¹.
  Eigen::Matrix3d Kinv = Eigen::Matrix3d::Identity();
  Kinv(0, 0) = 1.0 / k.fx;
  Kinv(1, 1) = 1.0 / k.fy;
  Kinv(0, 2) = -k.cx / k.fx;
  Kinv(1, 2) = -k.cy / k.fy;
  const Eigen::Matrix3d C = Kinv.transpose() * M * Kinv;
  const Eigen::Matrix2d Q = C.topLeftCorner<2, 2>();
  const Eigen::Vector2d centre = Q.ldlt().solve(-C.topRightCorner<2, 1>());
  const double f0 = centre.dot(C.topRightCorner<2, 1>()) + C(2, 2);  // conic value at the centre
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(Q);
  const Eigen::Vector2d lambda = eig.eigenvalues();  // ascending
  const double s0 = -f0 / lambda(0), s1 = -f0 / lambda(1);
  if (!(s0 > 0.0) || !(s1 > 0.0)) return false;
  ellipse->centre = centre;
  // The larger semi-axis belongs to the eigenvalue of smaller magnitude.
  const int major = s0 >= s1 ? 0 : 1;
  ellipse->semi_major = std::sqrt(std::max(s0, s1));
  ellipse->semi_minor = std::sqrt(std::min(s0, s1));
  const Eigen::Vector2d axis = eig.eigenvectors().col(major);
  double angle = std::atan2(axis.y(), axis.x());
  if (angle < 0.0) angle += std::numbers::pi;
  if (angle >= std::numbers::pi) angle -= std::numbers::pi;
  ellipse->angle = angle;
  return true;
}

}  // namespace cubreach::kinematics
