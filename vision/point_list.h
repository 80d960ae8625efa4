#pragma once

/// @file
/// Lists of image points as text: one "x y" pair per line (spaces, tabs or a comma between),
/// blank lines and lines starting with '#' ignored. Used by `cubreach vision fit-ellipse`.

#include <filesystem>
#include <istream>
#include <string>
#include <vector>

#include "vision/ellipse/ellipse.h"

namespace cubreach::vision {

/// Parses points; a malformed line (not two finite numbers) throws files::TableError
/// "SOURCE:LINE:COLUMN: MESSAGE". An input with no point is an empty list, not an error.
std::vector<Point2d> ParsePointList(std::istream& in, const std::string& source);

}  // namespace cubreach::vision
