#pragma once

/// @file
/// The two eyes at one head pose — camera poses from the head kinematics and the encoders —
/// and the geometry the gaze and the reach need from them: projection of a point into both
/// eyes, stereo triangulation with its reprojection error, the image of a sphere's centre
/// recovered from its fitted outline, and the image Jacobian of a fixed point with respect
/// to the head joints (for the gaze controller).
///
/// Everything here is real-time safe (fixed-size Eigen, no allocation, no exception) except
/// the StereoRig constructor's kinematics copy, which callers make before the loop starts.

#include <array>
#include <span>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hal/stereo_camera.h"
#include "kinematics/frames.h"

namespace cubreach::control {

/// Pixel coordinates of one point in both eyes (0 left, 1 right).
using StereoPoint = std::array<Eigen::Vector2d, 2>;

/// Camera poses of both eyes in the root frame. Copyable value type.
struct StereoRig {
  std::array<Eigen::Isometry3d, 2> X_RootCamera{Eigen::Isometry3d::Identity(),
                                                Eigen::Isometry3d::Identity()};
  std::array<Eigen::Isometry3d, 2> X_CameraRoot{Eigen::Isometry3d::Identity(),
                                                Eigen::Isometry3d::Identity()};
  hal::CameraIntrinsics intrinsics{};  ///< both eyes share them (as the simulator's do)

  /// The rig at head pose `head` (board order [rad]) with the torso at `torso`. Real-time safe.
  static StereoRig FromHead(const kinematics::IcubKinematics& kin,
                            std::span<const double, kinematics::kTorsoJoints> torso,
                            std::span<const double, kinematics::kHeadJoints> head,
                            const hal::CameraIntrinsics& intrinsics);

  /// Projects a root-frame point into eye `eye` (0 left, 1 right); false when it is behind it.
  bool Project(const Eigen::Vector3d& p_Root, int eye, Eigen::Vector2d* uv) const;
  /// Both eyes; false when the point is behind either.
  bool ProjectBoth(const Eigen::Vector3d& p_Root, StereoPoint* uv) const;
  /// The baseline between the optical centres [m].
  double baseline() const {
    return (X_RootCamera[0].translation() - X_RootCamera[1].translation()).norm();
  }
};

/// A triangulated point.
struct Triangulation {
  bool valid{false};
  Eigen::Vector3d p_Root{0, 0, 0};
  /// RMS over the four image coordinates of (reprojection − measurement) [px].
  double reprojection_rms_px{0.0};
  /// Distance from the midpoint between the eyes [m].
  double range_m{0.0};
};

/// Triangulates the point seen at `uv` in both eyes: the midpoint of the closest points of
/// the two viewing rays, refined by Gauss–Newton on the reprojection error. Invalid when the
/// rays are (nearly) parallel or diverge, or the point lands behind an eye. Real-time safe.
Triangulation Triangulate(const StereoRig& rig, const StereoPoint& uv);

/// Where the centre of a sphere projects, from the ellipse fitted to its outline in one eye:
/// the outline is the section of the circular cone tangent to the sphere, whose axis passes
/// through the centre, so the axis is the eigenvector of the cone's matrix with the odd-signed
/// eigenvalue. Off the optical axis this differs from the ellipse's centre (by ~1 px for the
/// demo's ball 20° off axis), which would bias triangulation by ~1 cm. Returns false (and
/// leaves `uv` alone) for a degenerate ellipse. `ellipse_angle_rad` is of the major axis from
/// the u axis towards v. Optionally gives the sphere's angular radius (sin = r / distance).
bool SphereCentreImage(const hal::CameraIntrinsics& k, const Eigen::Vector2d& ellipse_centre,
                       double semi_major_px, double semi_minor_px, double ellipse_angle_rad,
                       Eigen::Vector2d* uv, double* angular_radius_rad = nullptr);

/// ∂(u, v)/∂q_head (2 × 6, board order) of a point fixed in the root frame, seen by eye `eye`
/// at head pose `head`: turning joint i by dθ moves the camera, so the point moves in the
/// camera frame by −R_RootCameraᵀ (z_i × (p − a_i)) dθ. Real-time safe; false when the point
/// is behind the eye.
bool HeadImageJacobian(const kinematics::IcubKinematics& kin,
                       std::span<const double, kinematics::kTorsoJoints> torso,
                       std::span<const double, kinematics::kHeadJoints> head, int eye,
                       const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_Root,
                       Eigen::Vector2d* uv, Eigen::Matrix<double, 2, kinematics::kHeadJoints>* J);

}  // namespace cubreach::control
