// Fuzzes the "x y" point-line parser of `cubreach vision fit-ellipse` and the fit behind it:
// any bytes give points (all finite) or files::TableError naming <stdin>:line:column; the
// fit of whatever parses returns an ellipse with finite parameters or a reason.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>

#include "core/numeric_table.h"
#include "vision/ellipse/fit.h"
#include "vision/point_list.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    const auto points = cubreach::vision::ParsePointList(in, "<stdin>");
    for (const auto& p : points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) std::abort();
    }
    if (points.size() > 2000) return 0;  // keep each run fast
    cubreach::vision::FitOptions options;
    options.refine = true;
    const auto fit = cubreach::vision::FitEllipse(points, options);
    if (fit.ok()) {
      const auto& e = fit.ellipse;
      if (!std::isfinite(e.cx) || !std::isfinite(e.cy) || !std::isfinite(e.a) ||
          !std::isfinite(e.b) || !std::isfinite(e.angle) || !(e.a >= e.b) || !(e.b > 0.0)) {
        std::abort();
      }
    } else if (cubreach::vision::DescribeFailure(fit).empty()) {
      std::abort();
    }
  } catch (const cubreach::files::TableError& e) {
    if (std::string(e.what()).rfind("<stdin>:", 0) != 0) std::abort();
  }
  return 0;
}
