#include "vision/camera_matrix.h"

#include <cstddef>

namespace cubreach::vision {

cv::Mat CameraMatrix(const hal::CameraIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
}

cv::Mat DistortionVector(const hal::CameraIntrinsics& k) {
  cv::Mat d(5, 1, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(i) = k.distortion[static_cast<std::size_t>(i)];
  return d;
}

}  // namespace cubreach::vision
