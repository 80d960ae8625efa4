#include "apps/common/decimate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace cubreach::report {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

SeriesDecimator::SeriesDecimator(std::uint64_t rows, std::size_t buckets)
    : rows_(rows), buckets_(std::max<std::uint64_t>(buckets, 1)) {}

void SeriesDecimator::Add(double x, double y) {
  // Bucket of this row: rows_ rows over buckets_ runs (rows past rows_ go on past the last).
  const std::uint64_t bucket =
      rows_ <= buckets_
          ? row_
          : static_cast<std::uint64_t>(static_cast<long double>(row_) * buckets_ / rows_);
  if (bucket != bucket_) {
    FlushBucket();
    bucket_ = bucket;
  }
  if (std::isfinite(x) && std::isfinite(y)) {
    const Candidate c{row_, x, y};
    if (!any_) {
      first_ = last_ = min_x_ = max_x_ = min_y_ = max_y_ = c;
      any_ = true;
    } else {
      last_ = c;
      if (x < min_x_.x) min_x_ = c;
      if (x > max_x_.x) max_x_ = c;
      if (y < min_y_.y) min_y_ = c;
      if (y > max_y_.y) max_y_ = c;
    }
  }
  ++row_;
}

void SeriesDecimator::FlushBucket() {
  if (!any_) {
    // No point in a whole bucket: the line breaks (once, however many such buckets follow).
    if (!points_.empty() && !std::isnan(points_.back().x)) points_.push_back({kNaN, kNaN});
    return;
  }
  std::array<Candidate, kMaxPointsPerBucket> kept{first_, last_, min_x_, max_x_, min_y_, max_y_};
  std::sort(kept.begin(), kept.end(),
            [](const Candidate& a, const Candidate& b) { return a.row < b.row; });
  for (std::size_t i = 0; i < kept.size(); ++i) {
    if (i > 0 && kept[i].row == kept[i - 1].row) continue;
    const PlotPoint p{kept[i].x, kept[i].y};
    if (!points_.empty() && points_.back().x == p.x && points_.back().y == p.y) continue;
    points_.push_back(p);
  }
  any_ = false;
}

std::vector<PlotPoint> SeriesDecimator::Finish() {
  FlushBucket();
  if (!points_.empty() && std::isnan(points_.back().x)) points_.pop_back();
  return std::move(points_);
}

}  // namespace cubreach::report
