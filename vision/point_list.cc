#include "vision/point_list.h"

#include "core/numeric_table.h"

namespace cubreach::vision {

std::vector<Point2d> ParsePointList(std::istream& in, const std::string& source) {
  files::TableOptions options;
  options.exact_cols = 2;
  options.min_cols = 2;
  options.allow_empty = true;
  const files::NumericTable table = files::ParseNumericTable(in, source, options);
  std::vector<Point2d> points;
  points.reserve(static_cast<std::size_t>(table.num_rows));
  for (int r = 0; r < table.num_rows; ++r) points.push_back({table.at(r, 0), table.at(r, 1)});
  return points;
}

}  // namespace cubreach::vision
