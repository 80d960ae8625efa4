#pragma once

/// @file
/// Pinhole projection with a camera's intrinsics (distortion is ignored: the simulator's
/// cameras have none; undistort real points first), its derivatives, the exact image
/// Jacobian of a point carried by a chain (the "oracle" a learned model is compared with), and
/// the exact image of a sphere.
///
/// Pixel convention (OpenCV's): pixel (i, j) is centred on u = i, v = j; u to the right,
/// v down. A point (x, y, z) in the camera frame projects to u = fx·x/z + cx, v = fy·y/z + cy.

#include <span>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hal/stereo_camera.h"
#include "kinematics/dh_chain.h"

namespace cubreach::kinematics {

/// 2 × N image Jacobian, stored in place for N ≤ kMaxLinks.
using ImageJacobian = Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::ColMajor, 2, kMaxLinks>;

/// Projects `p_camera`. Returns false (and leaves `uv` alone) when the point is not in front of
/// the camera (z ≤ 1e-9 m).
bool Project(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_camera, Eigen::Vector2d* uv);

/// ∂(u, v)/∂p_camera at `p_camera` (z > 0).
Eigen::Matrix<double, 2, 3> ProjectionJacobian(const hal::CameraIntrinsics& k,
                                               const Eigen::Vector3d& p_camera);

/// True when (u, v) lies on the image: −0.5 ≤ u < width − 0.5, likewise v.
bool InImage(const hal::CameraIntrinsics& k, const Eigen::Vector2d& uv);

/// Image position of a point fixed in frame `frame` of `chain` (coordinates `p_frame`; frame N
/// = end frame) and its Jacobian with respect to all the chain's joint angles, for a camera at
/// X_CameraRoot (the root frame seen from the camera). Returns false when the point is behind
/// the camera or a size is wrong. Real-time safe.
bool ChainPointImageJacobian(const DhChain& chain, std::span<const double> q,
                             const Eigen::Vector3d& p_frame, int frame,
                             const Eigen::Isometry3d& X_CameraRoot, const hal::CameraIntrinsics& k,
                             Eigen::Vector2d* uv, ImageJacobian* J);

/// The outline of a sphere in an image: an ellipse (exact under the pinhole model).
struct ImageEllipse {
  Eigen::Vector2d centre{0.0, 0.0};  ///< [px]; the centroid of the sphere's silhouette
  double semi_major{0.0};            ///< [px]
  double semi_minor{0.0};            ///< [px]
  double angle{0.0};                 ///< of the major axis from the u axis, towards v [rad]
};

/// The exact image of a sphere of `radius` centred at `p_camera`. Returns false when the
/// sphere is not wholly in front of the camera (its outline would not be an ellipse).
bool ProjectSphere(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_camera, double radius,
                   ImageEllipse* ellipse);

}  // namespace cubreach::kinematics
