#include "vision/image_io.h"

#include <cmath>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.h"

namespace cubreach::vision {

namespace {

cv::Mat Read(const std::filesystem::path& path, int flags, const char* what) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    throw ImageError(fmt::format("{}: no such {} file", path.string(), what));
  }
  if (std::filesystem::is_directory(path, ec)) {
    throw ImageError(fmt::format("{}: is a directory, not an {} file", path.string(), what));
  }
  cv::Mat image;
  try {
    image = cv::imread(path.string(), flags);
  } catch (const cv::Exception& e) {
    throw ImageError(fmt::format("{}: cannot decode the {}: {}", path.string(), what, e.err));
  }
  if (image.empty()) {
    throw ImageError(fmt::format("{}: unreadable or not an image (empty, truncated or of an "
                                 "unknown format)",
                                 path.string()));
  }
  return image;
}

}  // namespace

cv::Mat ReadImage(const std::filesystem::path& path) {
  cv::Mat image = Read(path, cv::IMREAD_COLOR, "image");
  if (image.type() != CV_8UC3) {
    cv::Mat converted;
    image.convertTo(converted, CV_8UC3);
    image = converted;
  }
  return image;
}

cv::Mat ReadMask(const std::filesystem::path& path, cv::Size size) {
  cv::Mat mask = Read(path, cv::IMREAD_GRAYSCALE, "mask");
  if (mask.size() != size) {
    throw ImageError(fmt::format("{}: the mask is {}×{}, the image {}×{}", path.string(),
                                 mask.cols, mask.rows, size.width, size.height));
  }
  if (mask.depth() != CV_8U) {
    cv::Mat converted;
    mask.convertTo(converted, CV_8U);
    mask = converted;
  }
  return mask;
}

void WriteImage(const std::filesystem::path& path, const cv::Mat& image) {
  std::string ext = path.extension().string();
  if (ext.empty()) throw ImageError(fmt::format("{}: no extension to choose the format by", path.string()));
  std::vector<std::uint8_t> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(ext, image, bytes);
  } catch (const cv::Exception& e) {
    throw ImageError(fmt::format("{}: cannot encode as '{}': {}", path.string(), ext, e.err));
  }
  if (!ok) throw ImageError(fmt::format("{}: cannot encode as '{}'", path.string(), ext));
  try {
    files::WriteFileAtomically(
        path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  } catch (const std::exception& e) {
    throw ImageError(e.what());
  }
}

void DrawDetection(const Detection& d, const std::string& label, cv::Mat* bgr) {
  if (!d.found || bgr == nullptr || bgr->empty()) return;
  // Thickness and font scale with the image, so the overlay reads at 320×240 and larger.
  const int thick = std::max(1, bgr->cols / 320);
  const cv::Scalar ellipse_colour(0, 255, 0), axis_colour(255, 255, 0);
  constexpr int kShift = 4;  // sub-pixel drawing: coordinates × 16
  constexpr double kScale = 1 << kShift;
  const cv::Point centre(static_cast<int>(std::lround(d.u_px * kScale)),
                         static_cast<int>(std::lround(d.v_px * kScale)));
  const cv::Size axes(static_cast<int>(std::lround(d.semi_major_px * kScale)),
                      static_cast<int>(std::lround(d.semi_minor_px * kScale)));
  const double angle_deg = d.angle_rad * 180.0 / 3.14159265358979323846;
  cv::ellipse(*bgr, centre, axes, angle_deg, 0, 360, ellipse_colour, thick, cv::LINE_AA, kShift);
  const double c = std::cos(d.angle_rad), s = std::sin(d.angle_rad);
  auto at = [&](double du, double dv) {
    return cv::Point(static_cast<int>(std::lround((d.u_px + du) * kScale)),
                     static_cast<int>(std::lround((d.v_px + dv) * kScale)));
  };
  cv::line(*bgr, at(-d.semi_major_px * c, -d.semi_major_px * s),
           at(d.semi_major_px * c, d.semi_major_px * s), axis_colour, 1, cv::LINE_AA, kShift);
  cv::line(*bgr, at(d.semi_minor_px * s, -d.semi_minor_px * c),
           at(-d.semi_minor_px * s, d.semi_minor_px * c), axis_colour, 1, cv::LINE_AA, kShift);
  cv::circle(*bgr, centre, static_cast<int>(1.5 * kScale), cv::Scalar(0, 0, 255), cv::FILLED,
             cv::LINE_AA, kShift);
  if (!label.empty()) {
    const double font = 0.35 * std::max(1.0, bgr->cols / 320.0);
    const cv::Point org(static_cast<int>(d.u_px + d.semi_major_px + 3),
                        static_cast<int>(d.v_px - d.semi_minor_px));
    cv::putText(*bgr, label, org, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0), thick + 2,
                cv::LINE_AA);
    cv::putText(*bgr, label, org, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), thick,
                cv::LINE_AA);
  }
}

}  // namespace cubreach::vision
