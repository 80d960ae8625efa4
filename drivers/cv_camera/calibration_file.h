#pragma once

/// @file
/// Camera calibrations from OpenCV FileStorage YAML, as OpenCV's calibration programs write
/// them, so that a calibrated real camera drops in:
///  - one camera (samples/cpp/calibration.cpp, the camera_calibration tutorial):
///    `camera_matrix` (3 × 3), `distortion_coefficients` (4, 5, 8, 12 or 14 values),
///    `image_width`, `image_height`;
///  - a stereo pair (samples/cpp/stereo_calib.cpp): intrinsics.yml with `M1`, `D1`, `M2`,
///    `D2`, and extrinsics.yml with `R`, `T` (the right camera from the left one:
///    p_Right = R·p_Left + T).
/// Also accepted: `K`/`cameraMatrix` for the matrix and `D`/`distCoeffs` for the
/// distortion. Only OpenCV's 5-coefficient model (k1, k2, p1, p2, k3) is supported; longer
/// vectors are accepted when the extra coefficients are zero.

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "hal/stereo_camera.h"

namespace cubreach::cv_camera {

/// A calibration file that cannot be used; what() names the file and the key.
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Loads one camera's intrinsics. `eye` selects M1/D1 (left) or M2/D2 (right) in a stereo
/// intrinsics file; a single-camera file is read whatever `eye` is. The image size comes
/// from image_width/image_height when present, else from `default_size` (width, height) or,
/// when that is not given either, 2·cx + 1 by 2·cy + 1.
hal::CameraIntrinsics LoadCameraIntrinsics(const std::filesystem::path& path,
                                           hal::Eye eye = hal::Eye::kLeft,
                                           std::optional<std::pair<int, int>> default_size = {});

/// Loads the stereo extrinsics: X_RightLeft (p_Right = X_RightLeft · p_Left), from R (3 × 3
/// rotation, or a 3-vector Rodrigues rotation) and T (3-vector, in the units of the
/// calibration pattern — metres if its squares were given in metres).
Eigen::Isometry3d LoadStereoExtrinsics(const std::filesystem::path& path);

/// Writes intrinsics in the single-camera format (for tests and tools), atomically.
void SaveCameraIntrinsics(const std::filesystem::path& path, const hal::CameraIntrinsics& k);

/// What a stereo calibration file holds besides the cameras: how good it was.
struct StereoCalibrationNotes {
  double rms_px{0.0};  ///< reprojection error of the pair [px]
  int views{0};        ///< board views it was computed from
};

/// Writes a stereo pair's calibration as one file of stereo_calib.cpp's keys (M1, D1, M2, D2,
/// R, T) with image_width, image_height, rms_px and views, atomically. It serves as both eyes'
/// `left_calibration`/`right_calibration` and as the extrinsics (LoadStereoExtrinsics).
/// std::invalid_argument when the eyes' image sizes differ.
void SaveStereoCalibration(const std::filesystem::path& path, const hal::CameraIntrinsics& left,
                           const hal::CameraIntrinsics& right, const Eigen::Isometry3d& X_RightLeft,
                           const StereoCalibrationNotes& notes);

}  // namespace cubreach::cv_camera
