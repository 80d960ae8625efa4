#pragma once

/// @file
/// Stereo triangulation: the 3D point seen at two image points, given each camera's
/// intrinsics and pose, with its reprojection error.
///
/// Camera frame (OpenCV's): origin at the optical centre, x to the right of the image, y down,
/// z forward along the optical axis. A point (x, y, z) with z > 0 projects to pixel
/// (u, v) = (fx·x'' + cx, fy·y'' + cy), where (x'', y'') is (x/z, y/z) distorted by OpenCV's
/// model (k1, k2, p1, p2, k3). Pixel (i, j) is centred on (u, v) = (i, j).
///
/// Poses are Eigen isometries X_WorldCamera (the camera frame in world coordinates: a point
/// p_Camera is p_World = X_WorldCamera · p_Camera), supplied by the caller (the head
/// kinematics). Units: metres.
///
/// Everything here is real-time safe: no allocation, no exception.

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hal/stereo_camera.h"

namespace cubreach::vision {

/// Projects a point of the camera frame to pixels, with distortion. Returns false when the
/// point is not in front of the camera (z ≤ 1e-9 m) or the result is not finite.
bool ProjectPoint(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_Camera,
                  Eigen::Vector2d* uv);

/// Undoes the intrinsics and distortion of pixel `uv`: the normalised coordinates (x/z, y/z)
/// of the ray, by fixed-point iteration as cv::undistortPoints does. Returns false when the
/// iteration does not settle (far outside the calibrated field) or the input is not finite.
bool Undistort(const hal::CameraIntrinsics& k, const Eigen::Vector2d& uv, Eigen::Vector2d* xy);

enum class TriangulationStatus {
  kOk,
  kNonFinite,     ///< an input is NaN or infinite, or undistortion failed
  kParallelRays,  ///< the rays are (nearly) parallel: no depth
  kBehindCamera,  ///< the point is behind a camera
};
const char* ToString(TriangulationStatus status);

struct Triangulation {
  TriangulationStatus status{TriangulationStatus::kNonFinite};
  Eigen::Vector3d p_World{Eigen::Vector3d::Zero()};  ///< [m]
  double reprojection_error_px{0.0};  ///< RMS over both images of |projection − measurement|
  std::array<double, 2> eye_error_px{0.0, 0.0};  ///< left, right
  double ray_angle_rad{0.0};  ///< between the two rays at the point (conditioning)
  int iterations{0};          ///< Gauss–Newton iterations accepted
  bool ok() const { return status == TriangulationStatus::kOk; }
};

/// Triangulates the point seen at `uv_left` and `uv_right`: the midpoint of the closest
/// approach of the two rays, refined by Gauss–Newton on the reprojection error in both
/// images. Real-time safe.
Triangulation Triangulate(const hal::CameraIntrinsics& left, const Eigen::Isometry3d& X_WorldLeft,
                          const Eigen::Vector2d& uv_left, const hal::CameraIntrinsics& right,
                          const Eigen::Isometry3d& X_WorldRight, const Eigen::Vector2d& uv_right,
                          int max_iterations = 10);

}  // namespace cubreach::vision
