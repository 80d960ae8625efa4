#pragma once

/// @file
/// Thinning a plotted series to what its plot can show: a recording of a minute at 1 kHz has
/// 60,000 rows, a plot is about a thousand pixels wide. Plotting every row made SVGs of 20 MB
/// and took gnuplot a minute; a line through a few points per pixel column covers the same
/// pixels.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cubreach::report {

/// A point of a decimated series; NaN in both: a gap (no point in a whole bucket), where the
/// line breaks.
struct PlotPoint {
  double x;
  double y;
};

/// Decimates one series of `rows` points (one per row, in row order) for a plot about
/// `buckets` pixels wide: the rows are split into `buckets` runs of consecutive rows, and each
/// run keeps its first and last points and those where x and where y are least and greatest
/// (so at most kMaxPointsPerBucket, in row order; a point equal to the one before is kept
/// once). Every extreme is kept, and a line through the points kept crosses the same pixel
/// columns as one through all of them. With no more rows than buckets every point is kept.
/// Copyable.
class SeriesDecimator {
 public:
  static constexpr std::size_t kMaxPointsPerBucket = 6;

  SeriesDecimator(std::uint64_t rows, std::size_t buckets);

  /// The next row's point; NaN or infinity in either coordinate: none in this row.
  void Add(double x, double y);
  /// The points kept (call once, after the last Add).
  std::vector<PlotPoint> Finish();

 private:
  struct Candidate {
    std::uint64_t row;
    double x, y;
  };
  void FlushBucket();

  std::uint64_t rows_;
  std::uint64_t buckets_;
  std::uint64_t row_{0};
  std::uint64_t bucket_{0};
  bool any_{false};  // a point in the current bucket
  // first, last, least x, greatest x, least y, greatest y of the current bucket
  Candidate first_{}, last_{}, min_x_{}, max_x_{}, min_y_{}, max_y_{};
  std::vector<PlotPoint> points_;
};

}  // namespace cubreach::report
