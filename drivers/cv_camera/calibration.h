#pragma once

/// @file
/// The intrinsics of a camera backend's eyes: from an OpenCV calibration file when one is
/// given (calibration_file.h reads the formats), else the iCub's nominal ones scaled to
/// the image size.

#include <filesystem>

#include <opencv2/core/types.hpp>

#include "hal/stereo_camera.h"

namespace cubreach::cv_camera {

/// `file` empty: hal::CameraIntrinsics' nominal 320×240 values (fx = fy = 257.34, centre
/// in the middle) scaled to `image_size`. Otherwise the file's intrinsics for `eye` (a
/// stereo file's M1/D1 or M2/D2); std::runtime_error naming the file when it cannot be used
/// or was calibrated at another image size.
hal::CameraIntrinsics EyeIntrinsics(const std::filesystem::path& file, hal::Eye eye,
                                    cv::Size image_size);

}  // namespace cubreach::cv_camera
