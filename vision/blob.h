#pragma once

/// @file
/// From one blob (a connected component of a colour's mask) to a Detection: its area,
/// centroid and bounding box, its boundary points, a robust ellipse fit and the quality
/// figures. Shared by the fast Pipeline and by DetectReference, so that both give the same
/// result for the same blob to the last bit.
///
/// Boundary points are the midpoints of the "cracks" between a blob pixel and a 4-neighbour
/// outside the blob: (x ± ½, y) or (x, y ± ½). Unlike pixel centres they are not biased
/// inwards, and they lie on the boundary of the blob's pixel area. Cracks against the image
/// border (or the edge of a search window) are not the object's outline and are left out;
/// their share is the detection's border_fraction.

#include <cstdint>
#include <vector>

#include "vision/detection.h"
#include "vision/ellipse/ellipse.h"

namespace cubreach::vision::internal {

/// A rectangle in image pixels.
struct Rect {
  int x{0};
  int y{0};
  int width{0};
  int height{0};
  bool Contains(int px, int py) const {
    return px >= x && py >= y && px < x + width && py < y + height;
  }
};

/// A blob as a binary mask over its bounding box (non-zero = in the blob).
struct BlobMask {
  const std::uint8_t* data{nullptr};
  int stride{0};  ///< bytes between rows
  Rect box;       ///< in image coordinates
  bool at(int x, int y) const {  // image coordinates, any value
    if (!box.Contains(x, y)) return false;
    return data[(y - box.y) * stride + (x - box.x)] != 0;
  }
};

/// The BGR image the blob was found in, for sub-pixel edge location (may be empty).
struct ImageView {
  const std::uint8_t* data{nullptr};  ///< CV_8UC3 rows
  std::size_t step{0};                ///< bytes between rows
  int width{0};
  int height{0};
};

/// A boundary crack: blob pixel (x, y), the outside neighbour at (x + dx, y + dy).
struct Crack {
  int x;
  int y;
  int dx;
  int dy;
};

/// Buffers reused between calls (they grow to the largest blob seen, then stay).
struct BlobScratch {
  std::vector<Point2d> points;
  std::vector<Crack> cracks;
  std::vector<Point2d> snapped;
  std::vector<Point2d> kept;
  std::vector<Point2d> inliers;
  std::vector<Point2d> candidate;
  std::vector<double> residuals;
  std::vector<double> sorted;
  std::vector<std::uint8_t> sectors;
  std::vector<std::uint8_t> outside;
  std::vector<std::int32_t> queue;
};

/// Fills `out` (everything but window_used) from `blob`. `searched` is the region the blob
/// was searched in; cracks against its edge or the image's are border. Sets
/// `*touches_window_edge` when the blob touches an edge of `searched` that is not the image's
/// (the object may continue outside the window).
///
/// With object.subpixel each crack point is moved along its axis to where the image crosses
/// halfway between the colours 2.5 px inside and 2.5 px outside the blob: the point where the
/// pixel is half covered by the object, whatever the background and the shading (blur and
/// anti-aliasing mix colours linearly). Where the contrast is too low or no crossing is near,
/// the crack point stays.
void MeasureAndFit(const BlobMask& blob, const Rect& searched, const ImageView& image,
                   const ObjectConfig& object, FitMethod method, BlobScratch* scratch,
                   Detection* out, bool* touches_window_edge);

}  // namespace cubreach::vision::internal
