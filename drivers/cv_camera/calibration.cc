#include "drivers/cv_camera/calibration.h"

#include <stdexcept>

#include <fmt/format.h>

#include "drivers/cv_camera/calibration_file.h"

namespace cubreach::cv_camera {

hal::CameraIntrinsics EyeIntrinsics(const std::filesystem::path& file, hal::Eye eye,
                                    cv::Size image_size) {
  if (file.empty()) {
    hal::CameraIntrinsics k;
    const double scale = static_cast<double>(image_size.width) / k.width;
    k.fx *= scale;
    k.fy *= scale;
    k.width = image_size.width;
    k.height = image_size.height;
    k.cx = image_size.width / 2.0;
    k.cy = image_size.height / 2.0;
    return k;
  }
  const hal::CameraIntrinsics k =
      LoadCameraIntrinsics(file, eye, std::make_pair(image_size.width, image_size.height));
  if (k.width != image_size.width || k.height != image_size.height) {
    throw std::runtime_error(fmt::format(
        "{}: calibrated at {}x{}, but the {} camera gives {}x{} images", file.string(), k.width,
        k.height, eye == hal::Eye::kLeft ? "left" : "right", image_size.width, image_size.height));
  }
  return k;
}

}  // namespace cubreach::cv_camera
