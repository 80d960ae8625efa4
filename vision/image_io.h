#pragma once

/// @file
/// Reading and writing images for the vision tools, with errors that name the file, and the
/// detection overlay (the fitted ellipse drawn on the image, as in D3.5's Fig. 5).

#include <filesystem>
#include <stdexcept>
#include <string>

#include <opencv2/core/mat.hpp>

#include "vision/detection.h"

namespace cubreach::vision {

/// An image that cannot be read or written; what() names the file.
class ImageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads a colour image (any format OpenCV reads) as 8-bit BGR. Throws ImageError when the
/// file is missing, unreadable, not an image or empty.
cv::Mat ReadImage(const std::filesystem::path& path);

/// Reads a mask (non-zero = selected) as CV_8UC1; it must be `size`. Throws ImageError.
cv::Mat ReadMask(const std::filesystem::path& path, cv::Size size);

/// Writes `image` in the format of the file's extension (.png, .jpg, ...), atomically.
void WriteImage(const std::filesystem::path& path, const cv::Mat& image);

/// Draws a found detection on `bgr`: the ellipse, its axes and centre, and `label` beside it.
void DrawDetection(const Detection& detection, const std::string& label, cv::Mat* bgr);

}  // namespace cubreach::vision
