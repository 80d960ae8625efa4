#pragma once

/// @file
/// The vision pipeline: several coloured objects (the ball and the hand markers) found in one
/// pass over each image, with the same result as the plain OpenCV chain (DetectReference) to
/// the last bit, many times faster.
///
/// How:
///  - One lookup per pixel classifies it into all objects at once: a byte with one bit per
///    object, from a two-level table built from the colour database when the pipeline is made
///    (by running OpenCV's own cvtColor, calcBackProject and threshold on every 24-bit colour,
///    so the table reproduces them exactly). Cells of 8 × 8 × 8 colours whose colours all
///    classify alike take one entry; the others point to a block of 512 exact entries.
///  - The opening (3 × 3 rectangle, repeated for 5 × 5 and 7 × 7) runs on the bit image, eight
///    masks at once with byte-wise AND and OR, with OpenCV's border rules.
///  - Connected components come from runs (union-find over the run overlaps of adjacent rows,
///    8-connectivity), per object bit; only the largest blob's mask is painted for the boundary.
///  - Search windows (e.g. around the forward model's prediction) restrict the work to a part
///    of the image; the table lookups and the opening then run on the window plus a margin
///    that makes them exact there.
///
/// Threading: a Pipeline is used by one thread at a time (the vision thread). Detect does not
/// allocate once its buffers have grown to the image size and the largest blob.

#include <memory>
#include <span>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "hal/stereo_camera.h"
#include "vision/color_database.h"
#include "vision/detection.h"

namespace cubreach::vision {

/// Not copyable (large tables); movable.
class Pipeline {
 public:
  /// Looks up every object's colour in `db` (UnknownColorError lists the known names) and
  /// builds the classification table (~0.1 s). Throws std::invalid_argument for a bad config
  /// (no objects, more than kMaxObjects, bad sizes or thresholds).
  Pipeline(const ColorDatabase& db, PipelineConfig config);
  ~Pipeline();
  Pipeline(Pipeline&&) noexcept;
  Pipeline& operator=(Pipeline&&) noexcept;
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  const PipelineConfig& config() const;
  int num_objects() const;
  /// The colour models, in object order.
  const std::vector<ColorModel>& models() const;

  /// Detects every object in `bgr` (CV_8UC3). `windows`, when not empty, holds one entry per
  /// object; an enabled window restricts that object's search. Never throws; a bad image
  /// gives kBadImage for every object.
  void Detect(const cv::Mat& bgr, std::span<const SearchWindow> windows, EyeDetections* out);
  void Detect(const cv::Mat& bgr, EyeDetections* out) { Detect(bgr, {}, out); }

  /// Both eyes of `frame`; `windows` may be null (search the whole images).
  void Detect(const hal::StereoFrame& frame, const std::array<EyeWindows, 2>* windows,
              StereoDetections* out);

  /// The cleaned mask (0/255, CV_8UC1) of object `i` over the whole of the last image given
  /// to Detect, for overlays and tests. Objects searched in a window show that window only.
  cv::Mat LastMask(int i) const;

  /// The class byte of one colour (bit i set when object i accepts it), from the table.
  std::uint8_t Classify(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
  /// Fraction of the 8 × 8 × 8 cells of the table that need their exact block (memory use).
  double mixed_cell_fraction() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The reference: the plain chain of OpenCV calls (one cvtColor, then per object
/// calcBackProject, threshold, morphologyEx opening, connectedComponentsWithStats), with the
/// same blob measurement and fit as Pipeline. `masks`, when given, receives each object's
/// cleaned mask. Slow; Pipeline is tested against it.
void DetectReference(const cv::Mat& bgr, std::span<const ColorModel> models,
                     const PipelineConfig& config, EyeDetections* out,
                     std::vector<cv::Mat>* masks = nullptr);

}  // namespace cubreach::vision
