#include "vision/detection.h"

#include <cmath>

namespace cubreach::vision {

const char* ToString(DetectionStatus status) {
  switch (status) {
    case DetectionStatus::kFound: return "found";
    case DetectionStatus::kNotSearched: return "not searched";
    case DetectionStatus::kNoPixels: return "no pixels of the colour";
    case DetectionStatus::kTooSmall: return "largest blob too small";
    case DetectionStatus::kFitFailed: return "no ellipse fits the blob";
    case DetectionStatus::kBadImage: return "empty or non-BGR image";
  }
  return "?";
}

SearchWindow SearchWindow::Around(double u_px, double v_px, double half_size_px) {
  SearchWindow w;
  if (!std::isfinite(u_px) || !std::isfinite(v_px) || !(half_size_px > 0.0) ||
      !std::isfinite(half_size_px)) {
    return w;  // disabled: search the whole image
  }
  // Clamp far-off predictions so that the integer conversion stays defined.
  const double limit = 1e6;
  const double x0 = std::floor(std::clamp(u_px - half_size_px, -limit, limit));
  const double y0 = std::floor(std::clamp(v_px - half_size_px, -limit, limit));
  const double x1 = std::ceil(std::clamp(u_px + half_size_px, -limit, limit));
  const double y1 = std::ceil(std::clamp(v_px + half_size_px, -limit, limit));
  w.enabled = true;
  w.x = static_cast<std::int32_t>(x0);
  w.y = static_cast<std::int32_t>(y0);
  w.width = static_cast<std::int32_t>(x1 - x0) + 1;
  w.height = static_cast<std::int32_t>(y1 - y0) + 1;
  return w;
}

}  // namespace cubreach::vision

namespace cubreach::config {

void Schema<vision::ObjectConfig>::Describe(Fields<vision::ObjectConfig>* f) {
  using O = vision::ObjectConfig;
  f->Add("color", &O::color, "Name of the object's colour in the colour database", Required{},
         NonEmpty{});
  f->Add("min_likelihood", &O::min_likelihood,
         "Back-projection threshold: a pixel belongs to the colour when its histogram value "
         "exceeds this fraction of the peak",
         Range(0.0, 0.999));
  f->Add("open_size", &O::open_size,
         "Side of the square opening that removes specks: 1 (none), 3, 5 or 7 px",
         [](int v) -> std::optional<std::string> {
           if (v == 1 || v == 3 || v == 5 || v == 7) return std::nullopt;
           return fmt::format("expected 1, 3, 5 or 7, got {}", v);
         });
  f->Add("min_area_px", &O::min_area_px, "Smaller blobs are reported as too small",
         Range(1, 1 << 24));
  f->Add("subpixel", &O::subpixel,
         "Move boundary points to the half-way crossing of the image's colours across the "
         "edge (sub-pixel, independent of background and shading)");
  f->Add("robust", &O::robust,
         "Drop boundary points far from the fit (occlusions, merged blobs) and refit");
  f->Add("refine", &O::refine, "Refine the algebraic fit by orthogonal-distance least squares");
}

void Schema<vision::PipelineConfig>::Describe(Fields<vision::PipelineConfig>* f) {
  using P = vision::PipelineConfig;
  f->Add("objects", &P::objects, "The objects to detect (at most 8), in output order",
         Required{}, NonEmpty{}, [](const std::vector<vision::ObjectConfig>& v) -> std::optional<std::string> {
           if (v.size() <= static_cast<std::size_t>(vision::kMaxObjects)) return std::nullopt;
           return fmt::format("{} objects; at most {}", v.size(), vision::kMaxObjects);
         });
  f->Add("method", &P::method, "Ellipse fitter: edfe, b2ac or halir-flusser");
  f->Add("max_window_growths", &P::max_window_growths,
         "Doublings of a search window the object touches before the whole image is searched",
         Range(0, 16));
}

}  // namespace cubreach::config
