#include "vision/color_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace cubreach::vision {

namespace {

bool ValidName(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '_' || c == '-' || c == '.';
  });
}

}  // namespace

std::optional<std::string> CheckColorModel(const ColorModel& m) {
  if (!ValidName(m.name)) {
    return fmt::format(
        "colour name '{}' is not valid: use 1 to 64 letters, digits, '_', '-' or '.'", m.name);
  }
  if (m.hue_bins < 1 || m.hue_bins > 180) {
    return fmt::format("hue_bins is {}; expected 1 to 180", m.hue_bins);
  }
  if (m.saturation_bins < 1 || m.saturation_bins > 256) {
    return fmt::format("saturation_bins is {}; expected 1 to 256", m.saturation_bins);
  }
  if (m.value_min < 0 || m.value_max > 255 || m.value_min > m.value_max) {
    return fmt::format("value range [{}, {}] is not within [0, 255] or is empty", m.value_min,
                       m.value_max);
  }
  const std::size_t expected =
      static_cast<std::size_t>(m.hue_bins) * static_cast<std::size_t>(m.saturation_bins);
  if (m.histogram.size() != expected) {
    return fmt::format("the histogram has {} values; expected hue_bins × saturation_bins = {}",
                       m.histogram.size(), expected);
  }
  float peak = 0.0f;
  for (std::size_t i = 0; i < m.histogram.size(); ++i) {
    const float v = m.histogram[i];
    if (!std::isfinite(v) || v < 0.0f || v > 1.0f) {
      return fmt::format("histogram value {} (hue bin {}, saturation bin {}) is not in [0, 1]", v,
                         i / static_cast<std::size_t>(m.saturation_bins),
                         i % static_cast<std::size_t>(m.saturation_bins));
    }
    peak = std::max(peak, v);
  }
  if (!(peak > 0.0f)) return std::string("the histogram is all zero");
  if (m.pixels < 0) return fmt::format("pixels is {}; expected ≥ 0", m.pixels);
  return std::nullopt;
}

cv::Mat HistogramForOpenCv(const ColorModel& m) {
  const int sizes[3] = {m.hue_bins, m.saturation_bins, 1};
  cv::Mat hist(3, sizes, CV_32F);
  std::copy(m.histogram.begin(), m.histogram.end(), hist.ptr<float>());
  return hist;
}

namespace {

void CheckBgr(const cv::Mat& bgr, const char* what) {
  if (bgr.empty()) throw std::invalid_argument(fmt::format("{}: the image is empty", what));
  if (bgr.type() != CV_8UC3) {
    throw std::invalid_argument(fmt::format(
        "{}: expected an 8-bit 3-channel (BGR) image, got type {}", what, bgr.type()));
  }
}

// Histogram ranges shared by learning and back-projection: the value channel has one bin
// covering [value_min, value_max] (OpenCV's upper bounds are exclusive).
struct Ranges {
  std::array<float, 2> h{0.0f, 180.0f};
  std::array<float, 2> s{0.0f, 256.0f};
  std::array<float, 2> v;
  mutable std::array<const float*, 3> all;  // OpenCV takes const float**
  Ranges(int vmin, int vmax)
      : v{static_cast<float>(vmin), static_cast<float>(vmax + 1)}, all{h.data(), s.data(), v.data()} {}
  Ranges(const Ranges&) = delete;
  Ranges& operator=(const Ranges&) = delete;
};

ColorModel Learn(const cv::Mat& bgr, const cv::Mat& mask, std::string name,
                 const LearnOptions& opt, std::int64_t selected) {
  ColorModel m;
  m.name = std::move(name);
  m.hue_bins = opt.hue_bins;
  m.saturation_bins = opt.saturation_bins;
  if (selected < opt.min_pixels) {
    throw std::invalid_argument(fmt::format(
        "learning colour '{}': only {} pixels are selected; at least {} are needed", m.name,
        selected, opt.min_pixels));
  }
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  // Value range.
  if (opt.value_min) {
    m.value_min = *opt.value_min;
  } else {
    std::array<std::int64_t, 256> counts{};
    for (int y = 0; y < hsv.rows; ++y) {
      const cv::Vec3b* row = hsv.ptr<cv::Vec3b>(y);
      const std::uint8_t* mrow = mask.ptr<std::uint8_t>(y);
      for (int x = 0; x < hsv.cols; ++x) {
        if (mrow[x] != 0) ++counts[row[x][2]];
      }
    }
    const auto wanted = static_cast<std::int64_t>(
        std::floor(opt.value_percentile * static_cast<double>(selected)));
    std::int64_t seen = 0;
    int v = 0;
    for (; v < 255; ++v) {
      seen += counts[static_cast<std::size_t>(v)];
      if (seen > wanted) break;
    }
    m.value_min = std::max(0, v - opt.value_margin);
  }
  m.value_max = opt.value_max ? *opt.value_max : 255;
  // A model with the bins and value range set is checked before it is filled, so that wrong
  // options are reported as such.
  m.histogram.assign(static_cast<std::size_t>(m.hue_bins * m.saturation_bins), 1.0f);
  if (auto problem = CheckColorModel(m)) {
    throw std::invalid_argument(fmt::format("learning colour '{}': {}", m.name, *problem));
  }
  const Ranges ranges(m.value_min, m.value_max);
  const int channels[3] = {0, 1, 2};
  const int sizes[3] = {m.hue_bins, m.saturation_bins, 1};
  cv::Mat hist;
  cv::calcHist(&hsv, 1, channels, mask, hist, 3, sizes, ranges.all.data(), true, false);
  const int hb = m.hue_bins, sb = m.saturation_bins;
  std::vector<double> h(static_cast<std::size_t>(hb * sb));
  const float* src = hist.ptr<float>();
  std::int64_t counted = 0;
  for (std::size_t i = 0; i < h.size(); ++i) {
    h[i] = src[i];
    counted += static_cast<std::int64_t>(src[i]);
  }
  if (counted < opt.min_pixels) {
    throw std::invalid_argument(fmt::format(
        "learning colour '{}': only {} of the {} selected pixels have a value in [{}, {}]; at "
        "least {} are needed",
        m.name, counted, selected, m.value_min, m.value_max, opt.min_pixels));
  }
  if (opt.smooth) {
    std::vector<double> t(h.size());
    auto at = [&](const std::vector<double>& v, int i, int j) {
      return v[static_cast<std::size_t>(i * sb + j)];
    };
    for (int i = 0; i < hb; ++i) {  // hue is circular
      for (int j = 0; j < sb; ++j) {
        t[static_cast<std::size_t>(i * sb + j)] =
            0.25 * at(h, (i + hb - 1) % hb, j) + 0.5 * at(h, i, j) + 0.25 * at(h, (i + 1) % hb, j);
      }
    }
    for (int i = 0; i < hb; ++i) {  // saturation is not: the ends keep their own weight
      for (int j = 0; j < sb; ++j) {
        const double left = at(t, i, std::max(0, j - 1)), right = at(t, i, std::min(sb - 1, j + 1));
        h[static_cast<std::size_t>(i * sb + j)] = 0.25 * left + 0.5 * at(t, i, j) + 0.25 * right;
      }
    }
  }
  const double peak = *std::max_element(h.begin(), h.end());
  m.histogram.resize(h.size());
  for (std::size_t i = 0; i < h.size(); ++i) {
    m.histogram[i] = static_cast<float>(h[i] / peak);
  }
  m.pixels = counted;
  return m;
}

}  // namespace

ColorModel LearnColor(const cv::Mat& bgr, const cv::Mat& mask, std::string name,
                      const LearnOptions& options) {
  CheckBgr(bgr, "learning a colour");
  if (mask.empty() || mask.type() != CV_8UC1 || mask.size() != bgr.size()) {
    throw std::invalid_argument(fmt::format(
        "learning colour '{}': the mask must be an 8-bit single-channel image of the image's "
        "size {}×{}, got {}×{} of type {}",
        name, bgr.cols, bgr.rows, mask.cols, mask.rows, mask.empty() ? -1 : mask.type()));
  }
  const std::int64_t selected = cv::countNonZero(mask);
  return Learn(bgr, mask, std::move(name), options, selected);
}

ColorModel LearnColor(const cv::Mat& bgr, const cv::Rect& roi, std::string name,
                      const LearnOptions& options) {
  CheckBgr(bgr, "learning a colour");
  if (roi.width <= 0 || roi.height <= 0 || roi.x < 0 || roi.y < 0 ||
      roi.x + roi.width > bgr.cols || roi.y + roi.height > bgr.rows) {
    throw std::invalid_argument(fmt::format(
        "learning colour '{}': the region {},{},{},{} (x,y,w,h) is empty or not inside the "
        "{}×{} image",
        name, roi.x, roi.y, roi.width, roi.height, bgr.cols, bgr.rows));
  }
  cv::Mat mask = cv::Mat::zeros(bgr.size(), CV_8UC1);
  mask(roi).setTo(255);
  return Learn(bgr, mask, std::move(name), options, static_cast<std::int64_t>(roi.area()));
}

void BackProject(const cv::Mat& hsv, const ColorModel& model, cv::Mat* out) {
  const Ranges ranges(model.value_min, model.value_max);
  const int channels[3] = {0, 1, 2};
  const cv::Mat hist = HistogramForOpenCv(model);
  cv::calcBackProject(&hsv, 1, channels, hist, *out, ranges.all.data(), 255.0, true);
}

}  // namespace cubreach::vision
