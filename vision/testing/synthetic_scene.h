#pragma once

/// @file
/// Synthetic camera images for the vision tests and benchmarks: shaded balls (Lambertian
/// spheres seen as discs, anti-aliased by supersampling) in front of clutter, partly hidden by
/// occluders, blurred and noisy. The ground truth is exact: each ball's outline is the circle
/// given, each visible-area mask is known.
///
/// Not part of the vision library (target cubreach_vision_synthetic).

#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace cubreach::vision::testing {

/// A ball: its outline is the circle (cx, cy, radius) in pixels.
struct Ball {
  double cx{0.0};
  double cy{0.0};
  double radius{10.0};
  cv::Vec3d bgr{40.0, 40.0, 200.0};  ///< albedo, 0–255 per channel
};

/// A convex polygon drawn in front of everything given before it.
struct Occluder {
  std::vector<cv::Point2d> polygon;
  cv::Vec3d bgr{128.0, 128.0, 128.0};
};

struct SceneOptions {
  int width{320};
  int height{240};
  std::uint64_t seed{1};
  int clutter_shapes{30};  ///< random rectangles and ellipses behind the balls
  /// Clutter hues stay at least `hue_gap` (OpenCV units, H in [0, 180)) away from these.
  std::vector<double> avoid_hues;
  double hue_gap{22.0};
  double blur_sigma{0.8};   ///< Gaussian blur [px], 0 = none
  double noise_sigma{2.0};  ///< Gaussian noise per channel [grey levels]
  double ambient{0.3};      ///< shading: ambient + (1 − ambient)·max(0, n·l)
  cv::Vec3d light{-0.35, -0.45, 0.82};  ///< towards the light (x right, y down, z to the camera)
  int supersample{8};       ///< sub-samples per pixel side on ball and occluder edges
};

struct Scene {
  cv::Mat bgr;                        ///< CV_8UC3
  std::vector<cv::Mat> visible_masks;  ///< per ball: 255 where ≥ half the pixel shows it
};

/// Renders the balls (in order, later in front) and then the occluders, over clutter.
Scene RenderScene(const SceneOptions& options, std::span<const Ball> balls,
                  std::span<const Occluder> occluders = {});

/// A BGR colour of hue `hue` (OpenCV units), saturation and value in [0, 1].
cv::Vec3d HsvToBgr(double hue, double saturation, double value);

}  // namespace cubreach::vision::testing
