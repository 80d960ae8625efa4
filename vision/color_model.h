#pragma once

/// @file
/// A colour, as D3.5 describes it: the hue–saturation histogram of an object's pixels in HSV,
/// learned from an image of the object, with the range of values (brightness) it was seen in.
/// Segmentation back-projects the histogram onto an image: each pixel gets the (peak-
/// normalised) frequency of its hue and saturation among the object's pixels, 0 when its
/// value is outside the range.
///
/// HSV is OpenCV's 8-bit HSV (cv::COLOR_BGR2HSV): H in [0, 180), S and V in [0, 256).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace cubreach::vision {

/// One learned colour. Copyable.
struct ColorModel {
  std::string name;         ///< letters, digits, '_', '-', '.'
  int hue_bins{30};         ///< over H in [0, 180)
  int saturation_bins{32};  ///< over S in [0, 256)
  int value_min{0};         ///< V range the colour is accepted in, inclusive
  int value_max{255};
  /// hue_bins × saturation_bins, hue-major; normalised so that the largest bin is 1.
  std::vector<float> histogram;
  std::int64_t pixels{0};  ///< pixels it was learned from
  std::string source;      ///< where it was learned (free text, for people)

  float at(int hue_bin, int saturation_bin) const {
    return histogram[static_cast<std::size_t>(hue_bin * saturation_bins + saturation_bin)];
  }
};

/// What is wrong with `model`, or nothing.
std::optional<std::string> CheckColorModel(const ColorModel& model);

struct LearnOptions {
  int hue_bins{30};
  int saturation_bins{32};
  /// The value range; when unset, value_min is the `value_percentile` of the selected pixels'
  /// V minus `value_margin` (dark pixels have unreliable hue) and value_max is 255.
  std::optional<int> value_min;
  std::optional<int> value_max;
  double value_percentile{0.01};
  int value_margin{10};
  /// Smooth the histogram with a [1 2 1] kernel along hue (circularly) and saturation, so that
  /// colours between those seen while learning are not rejected.
  bool smooth{true};
  /// Fewer selected pixels than this is an error.
  int min_pixels{20};
};

/// Learns a colour from the pixels of `bgr` (CV_8UC3) where `mask` (CV_8UC1, same size) is
/// non-zero. Throws std::invalid_argument naming the problem (empty image, wrong type or
/// size, too few pixels).
ColorModel LearnColor(const cv::Mat& bgr, const cv::Mat& mask, std::string name,
                      const LearnOptions& options = {});

/// Learns a colour from the pixels of `bgr` inside `roi`.
ColorModel LearnColor(const cv::Mat& bgr, const cv::Rect& roi, std::string name,
                      const LearnOptions& options = {});

/// The histogram as OpenCV wants it for calcBackProject: a 3-D CV_32F matrix
/// hue_bins × saturation_bins × 1, the single value bin covering [value_min, value_max].
cv::Mat HistogramForOpenCv(const ColorModel& model);

/// Back-projects `model` on `hsv` (CV_8UC3, from cv::COLOR_BGR2HSV) into `out` (CV_8UC1):
/// 255 × the histogram value of each pixel's (H, S), 0 when V is outside the range.
void BackProject(const cv::Mat& hsv, const ColorModel& model, cv::Mat* out);

}  // namespace cubreach::vision
