#pragma once

/// @file
/// What the vision pipeline reports: per object and per eye a fixed-size plain struct (found
/// flag, ellipse, blob area, quality, capture time), and how it is configured.
///
/// The result types are trivially copyable and of fixed size, so that the vision thread can
/// publish them to the real-time loop through an rt::TripleBuffer<StereoDetections>.
/// "Not found" is a status, never an exception, and no field is ever NaN.

#include <array>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "core/config_schema.h"
#include "hal/stereo_camera.h"
#include "vision/ellipse/fit.h"

namespace cubreach::vision {

/// Objects one pipeline detects at most (one bit each in the per-pixel class byte).
inline constexpr int kMaxObjects = 8;

enum class DetectionStatus : std::uint8_t {
  kFound,
  kNotSearched,  ///< no frame yet, or the object is not configured
  kNoPixels,     ///< no pixel of the colour (after the clean-up) in the search region
  kTooSmall,     ///< the largest blob is smaller than min_area_px
  kFitFailed,    ///< the blob's boundary gave no ellipse (see fit_status)
  kBadImage,     ///< the image is empty or not 8-bit BGR
};
const char* ToString(DetectionStatus status);

/// One object in one image. Plain and trivially copyable; every field is finite.
struct Detection {
  bool found{false};
  DetectionStatus status{DetectionStatus::kNotSearched};
  FitStatus fit_status{FitStatus::kOk};  ///< why the fit failed when status == kFitFailed
  bool window_used{false};  ///< a search window restricted the search
  // The ellipse (valid when found).
  double u_px{0.0};  ///< centre, sub-pixel [px]
  double v_px{0.0};
  double semi_major_px{0.0};
  double semi_minor_px{0.0};
  double angle_rad{0.0};  ///< of the major axis from the u axis towards v, in [0, π)
  // The blob (valid when area_px > 0, even when the fit failed).
  std::int32_t area_px{0};
  double centroid_u_px{0.0};  ///< of the blob's pixels [px]
  double centroid_v_px{0.0};
  std::int32_t bbox_x{0};  ///< bounding box of the blob [px]
  std::int32_t bbox_y{0};
  std::int32_t bbox_width{0};
  std::int32_t bbox_height{0};
  // Quality.
  std::int32_t boundary_points{0};  ///< boundary points the final fit used
  double fit_rms_px{0.0};           ///< their RMS orthogonal distance to the ellipse [px]
  double border_fraction{0.0};      ///< of the blob's boundary on the image (or window) border
  double inlier_fraction{0.0};      ///< of the usable boundary points kept by the robust fit
};

/// Every object in one image, in the order of PipelineConfig::objects.
struct EyeDetections {
  std::array<Detection, kMaxObjects> objects{};
  std::int32_t num_objects{0};
  std::int64_t capture_ns{0};  ///< when the image was taken (robot clock)
  std::uint64_t sequence{0};   ///< of the frame (hal::StereoFrame::sequence)
};

/// Both eyes of one stereo pair.
struct StereoDetections {
  std::array<EyeDetections, 2> eyes{};
  std::uint64_t sequence{0};
  const EyeDetections& eye(hal::Eye e) const { return eyes[static_cast<std::size_t>(e)]; }
  EyeDetections& eye(hal::Eye e) { return eyes[static_cast<std::size_t>(e)]; }
};

static_assert(std::is_trivially_copyable_v<StereoDetections>);
static_assert(std::is_standard_layout_v<StereoDetections>);

/// Where to look for an object: a rectangle in pixels (clipped to the image). When the object
/// touches the rectangle's edge the window is grown and the search repeated, so that a
/// window that is too small costs time, not accuracy.
struct SearchWindow {
  bool enabled{false};
  std::int32_t x{0};
  std::int32_t y{0};
  std::int32_t width{0};
  std::int32_t height{0};
  /// A window of half-size `half_size_px` around (u, v), e.g. a forward-model prediction.
  static SearchWindow Around(double u_px, double v_px, double half_size_px);
};
using EyeWindows = std::array<SearchWindow, kMaxObjects>;

/// One object to detect.
struct ObjectConfig {
  std::string color;           ///< name in the colour database
  double min_likelihood{0.02};  ///< back-projection threshold, fraction of the histogram peak
  int open_size{3};            ///< morphological opening kernel side: 1 (none), 3, 5 or 7
  int min_area_px{6};          ///< smaller blobs are "too small"
  bool subpixel{true};         ///< locate boundary points on the image's edge, sub-pixel
  bool robust{true};           ///< drop boundary points far from the fit (occlusions) and refit
  bool refine{true};           ///< geometric (orthogonal-distance) refinement of the fit
};

struct PipelineConfig {
  std::vector<ObjectConfig> objects;
  FitMethod method{FitMethod::kEdfe};
  int max_window_growths{3};  ///< doublings of a search window before searching the frame
};

}  // namespace cubreach::vision

namespace cubreach::config {
template <>
struct EnumNames<vision::FitMethod> {
  static constexpr std::array<std::pair<vision::FitMethod, std::string_view>, 3> kNames{{
      {vision::FitMethod::kEdfe, "edfe"},
      {vision::FitMethod::kB2ac, "b2ac"},
      {vision::FitMethod::kHalirFlusser, "halir-flusser"},
  }};
};
template <>
struct Schema<vision::ObjectConfig> {
  static void Describe(Fields<vision::ObjectConfig>* f);
};
template <>
struct Schema<vision::PipelineConfig> {
  static void Describe(Fields<vision::PipelineConfig>* f);
};
}  // namespace cubreach::config
