#pragma once

/// @file
/// A camera's intrinsics as OpenCV takes them: the camera matrix and the distortion vector
/// (k1, k2, p1, p2, k3), for solvePnP, calibration files and the like.

#include <opencv2/core.hpp>

#include "hal/stereo_camera.h"

namespace cubreach::vision {

/// [fx 0 cx; 0 fy cy; 0 0 1], CV_64F.
cv::Mat CameraMatrix(const hal::CameraIntrinsics& k);

/// The 5 × 1 distortion vector (k1, k2, p1, p2, k3), CV_64F.
cv::Mat DistortionVector(const hal::CameraIntrinsics& k);

}  // namespace cubreach::vision
