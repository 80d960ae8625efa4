#pragma once

/// @file
/// A synchronised pair of cameras (the iCub's eyes).

#include <array>
#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

#include "hal/types.h"

namespace cubreach::hal {

enum class Eye { kLeft = 0, kRight = 1 };

/// Pinhole intrinsics with OpenCV's distortion model (k1, k2, p1, p2, k3).
struct CameraIntrinsics {
  int width{320};
  int height{240};
  double fx{257.34};
  double fy{257.34};
  double cx{160.0};
  double cy{120.0};
  std::array<double, 5> distortion{};
};

/// Copies the image size and the pinhole parameters (width, height, fx, fy, cx, cy) between two
/// types that name them so: CameraIntrinsics, the shm ring's fixed layout, the dataset's header.
template <typename From, typename To>
void CopyPinhole(const From& from, To* to) {
  to->width = from.width;
  to->height = from.height;
  to->fx = from.fx;
  to->fy = from.fy;
  to->cx = from.cx;
  to->cy = from.cy;
}

/// One stereo pair. Images are 8-bit BGR (CV_8UC3).
struct StereoFrame {
  cv::Mat left;
  cv::Mat right;
  std::int64_t left_capture_ns{0};  ///< on the robot's clock
  std::int64_t right_capture_ns{0};
  std::uint64_t sequence{0};  ///< increases by at least 1 per pair; 0 = no pair yet
  const cv::Mat& image(Eye eye) const { return eye == Eye::kLeft ? left : right; }
  std::int64_t capture_ns() const { return (left_capture_ns + right_capture_ns) / 2; }
};

/// Threading: Grab is called from the vision thread, never from the real-time loop.
class StereoCamera {
 public:
  StereoCamera() = default;
  StereoCamera(const StereoCamera&) = delete;
  StereoCamera& operator=(const StereoCamera&) = delete;
  virtual ~StereoCamera() = default;

  virtual CameraIntrinsics intrinsics(Eye eye) const = 0;

  /// Waits up to `timeout_ns` for a pair newer than `frame->sequence` and stores it in
  /// `frame` (reusing its buffers). Returns kTimeout when none came, kFault when the cameras
  /// are gone.
  virtual Status Grab(StereoFrame* frame, std::int64_t timeout_ns) = 0;

  /// Why the last Grab returned kFault, when the backend can say (empty otherwise).
  virtual std::string last_error() const { return {}; }
};

}  // namespace cubreach::hal
