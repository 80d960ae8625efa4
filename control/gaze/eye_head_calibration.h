#pragma once

/// @file
/// Where the eyes are on the head: a chessboard held still and seen from several head
/// postures, with the head encoders at each.
///
///  - **Camera in the eye** (hand–eye calibration, OpenCV's `calibrateHandEye`, Park's method):
///    the board's pose in each camera (`solvePnP`) and the eye's last link in the root frame
///    (the head kinematics at the encoders) give, per eye, the camera's pose in that link;
///    refined by bundle adjustment (every corner's reprojection, the board's pose free) and
///    compared with the kinematics' own (its HN). Hand–eye alone is the start: from head
///    motions of ~10° its rotation is only good to ~0.5°.
///  - **The eyes' encoder zeros** (tilt, version, vergence): with the camera where the
///    kinematics put it, the offsets to add to the encoders' readings, and the board's pose in
///    the root frame, that make every corner reproject best in both eyes (Levenberg–Marquardt).
///    The neck's zeros are taken as right: an error there mostly moves the whole view, which
///    the unknown board pose absorbs.
///
/// Not real-time.

#include <array>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core/types.hpp>

#include "hal/stereo_camera.h"
#include "kinematics/frames.h"
#include "vision/chessboard_calibration.h"

namespace cubreach::control {

/// One head posture: the encoders and the board's corners in each eye (empty: not found), in
/// vision::FindChessboard's order.
struct EyeHeadView {
  std::array<double, kinematics::kHeadJoints> head{};    ///< [rad], board order
  std::array<double, kinematics::kTorsoJoints> torso{};  ///< [rad], board order
  std::array<std::vector<cv::Point2f>, 2> corners;       ///< left, right
};

struct EyeHeadCalibration {
  int views{0};
  /// The camera in its eye's last link: from hand–eye alone, refined by the bundle
  /// (X_LinkCamera, with the encoders as read), and as the kinematics have it; how far the
  /// refined one is from the kinematics' [deg], [m]. Left, right.
  std::array<Eigen::Isometry3d, 2> X_LinkCamera_hand_eye{Eigen::Isometry3d::Identity(),
                                                         Eigen::Isometry3d::Identity()};
  std::array<Eigen::Isometry3d, 2> X_LinkCamera{Eigen::Isometry3d::Identity(),
                                                Eigen::Isometry3d::Identity()};
  std::array<Eigen::Isometry3d, 2> X_LinkCamera_kinematics{Eigen::Isometry3d::Identity(),
                                                           Eigen::Isometry3d::Identity()};
  std::array<double, 2> camera_rotation_error_deg{};
  std::array<double, 2> camera_offset_m{};
  /// Offsets to add to the eyes' encoder readings (tilt, version, vergence) [rad]: a new
  /// zero_deg is the old one minus the offset, in degrees.
  std::array<double, 3> eye_zero_offsets_rad{};
  Eigen::Isometry3d X_RootBoard{Eigen::Isometry3d::Identity()};
  /// Corner reprojection RMS over both eyes and every view [px], with the encoders as read
  /// (the board's pose fitted) and with the offsets.
  double rms_as_read_px{0.0};
  double rms_with_offsets_px{0.0};
  double rms_mounting_px{0.0};  ///< with the refined cameras and the encoders as read
};

/// std::invalid_argument with fewer than 3 views seen by both eyes, or when OpenCV fails.
EyeHeadCalibration CalibrateEyeHead(const std::vector<EyeHeadView>& views,
                                    const vision::Chessboard& board,
                                    const std::array<hal::CameraIntrinsics, 2>& eyes,
                                    const kinematics::IcubKinematics& kinematics);

}  // namespace cubreach::control
