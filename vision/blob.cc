#include "vision/blob.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace cubreach::vision::internal {

namespace {

// The blob must cover at least this fraction of the fitted ellipse's area.
constexpr double kMinFill = 0.3;
// A fitted ellipse much larger than its blob is not the blob's outline (e.g. a thin straight
// streak fitted by a huge flat ellipse).
constexpr double kMaxAxisOverBox = 4.0;
// Boundary points within this distance of the fit are always kept: crack points of a
// digitised outline lie within about ±0.5 px of it, sub-pixel edge points within a few tenths.
constexpr double kMinTrimDistancePx = 1.0;
constexpr double kMinTrimDistanceSubpixelPx = 0.5;
constexpr double kTrimSigmas = 3.0;
// Least colour difference (Euclidean, BGR grey levels) across an edge for locating it.
constexpr double kMinEdgeContrast = 20.0;
// Consensus search for occlusions: the turn is cut into this many sectors.
constexpr int kSectors = 16;
// The inner reference colour must be within acos(√0.95) ≈ 13° of the object's colour
// direction.
constexpr double kMinChromaCos2 = 0.95;
// A sample between the references may differ from the best mixture of the two by this
// fraction of the edge's contrast.
constexpr double kMaxModelResidual = 0.2;
// The background beyond the outer reference may change by this fraction of the edge's
// contrast at most.
constexpr double kMaxOuterChange = 0.25;
// Second pass: stop when a round moves centre and axes by less than this in total [px].
constexpr double kSnapConvergedPx = 0.05;
// Second pass: how far from the first fit's outline an edge is looked for [px].
constexpr double kMaxSnapDistancePx = 6.0;

// Locates the object's edge on the axis through blob pixel (x, y) in direction (dx, dy),
// among the colour steps between positions o and o + 1 (in pixels from (x, y)) for o in
// [lo, hi]. The largest step is taken as the edge; the colours 1.5 px either side of it are
// the references (near enough to see a ball's shaded rim rather than the next object, far
// enough to be clear of most of the blur — symmetric blur leaks into both alike and does not
// move the result). Each sample is then explained as c·s·Â + (1 − c)·B: the object's colour
// direction Â (inner reference, normalised) scaled by an unknown shading s, plus the
// background colour B (outer reference). c, the object's coverage, is immune to the shading
// (which changes the intensity of a matte object, not its chromaticity); the edge is where
// c = ½, interpolated between samples. Where Â and B are nearly parallel (e.g. a dark
// background) c and s cannot be told apart and the plain two-colour fraction is used.
// Returns false when the samples leave the image, the contrast is too low or there is no
// crossing.
bool LocateEdge(const ImageView& im, int x, int y, int dx, int dy, int lo, int hi, Point2d* edge) {
  constexpr int kMaxSamples = 16;
  const int first = lo - 1, last = hi + 3, count = last - first + 1;
  if (count > kMaxSamples || count < 5) return false;
  const int xa = x + first * dx, ya = y + first * dy, xb = x + last * dx, yb = y + last * dy;
  if (std::min({xa, xb, ya, yb}) < 0 || std::max(xa, xb) >= im.width ||
      std::max(ya, yb) >= im.height) {
    return false;
  }
  double c[kMaxSamples][3];
  for (int k = 0; k < count; ++k) {
    const std::uint8_t* p = im.data + static_cast<std::size_t>(ya + k * dy) * im.step +
                            3 * static_cast<std::size_t>(xa + k * dx);
    c[k][0] = p[0], c[k][1] = p[1], c[k][2] = p[2];
  }
  auto dot = [&](const double* a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  };
  auto diff2 = [&](int a, int b) {
    const double d[3] = {c[a][0] - c[b][0], c[a][1] - c[b][1], c[a][2] - c[b][2]};
    return dot(d, d);
  };
  // The object's chromaticity: the colour direction of the blob pixel (x, y) itself (which
  // may lie outside the samples when the search is far from the crack).
  const std::uint8_t* po =
      im.data + static_cast<std::size_t>(y) * im.step + 3 * static_cast<std::size_t>(x);
  const double own[3] = {static_cast<double>(po[0]), static_cast<double>(po[1]),
                         static_cast<double>(po[2])};
  const double own2 = dot(own, own);
  if (!(own2 > 0.0)) return false;
  // Indices into c: the sample at position p is c[p − first]. The edge is the largest step
  // whose inner reference has the object's chromaticity (a matte object's shading changes
  // its intensity only), so that a step between two background colours just outside a dim
  // rim is not taken for the object's edge.
  int j = -1;
  for (int k = lo - first; k <= hi - first; ++k) {
    const double* inner = c[k - 1];
    const double ii = dot(inner, inner), io = dot(inner, own);
    if (!(io > 0.0) || io * io < kMinChromaCos2 * ii * own2) continue;
    if (j < 0 || diff2(k, k + 1) > diff2(j, j + 1)) j = k;
  }
  if (j < 0) return false;
  const int in = j - 1, out = j + 2;
  const double contrast2 = diff2(in, out);
  if (contrast2 < kMinEdgeContrast * kMinEdgeContrast) return false;
  // Another edge just outside (the background is not flat beyond the reference): the
  // reference is a mixture and the crossing would move; no point rather than a wrong one.
  if (diff2(out, out + 1) > kMaxOuterChange * kMaxOuterChange * contrast2) return false;
  const double* bg = c[out];
  const double in_norm = std::sqrt(dot(c[in], c[in]));
  const double bb = dot(bg, bg);
  double a_hat[3] = {0.0, 0.0, 0.0};
  if (in_norm > 0.0) {
    for (int i = 0; i < 3; ++i) a_hat[i] = c[in][i] / in_norm;
  }
  const double ab = dot(a_hat, bg);
  const double det = bb - ab * ab;  // |B|² sin²(angle between Â and B)
  const bool shading_free = in_norm > 0.0 && det >= kMinEdgeContrast * kMinEdgeContrast;
  const double d[3] = {c[in][0] - bg[0], c[in][1] - bg[1], c[in][2] - bg[2]};
  const double dd = dot(d, d);
  auto coverage = [&](int k) {
    if (shading_free) {
      // Least squares for (c·s, 1 − c) on the basis (Â, B): 1 − c = (|Â|²·B·P − Â·B·Â·P)/det.
      const double beta = (dot(bg, c[k]) - ab * dot(a_hat, c[k])) / det;
      return 1.0 - beta;
    }
    const double p[3] = {c[k][0] - bg[0], c[k][1] - bg[1], c[k][2] - bg[2]};
    return dot(p, d) / dd;
  };
  if (shading_free) {
    // Every sample between the references must be a mixture of the two (a third colour
    // means another edge nearby, and a crossing that is not the object's).
    const double limit2 = kMaxModelResidual * kMaxModelResidual * contrast2;
    for (int k = in + 1; k < out; ++k) {
      const double pa = dot(a_hat, c[k]), pb = dot(bg, c[k]);
      const double alpha = (bb * pa - ab * pb) / det, beta = (pb - ab * pa) / det;
      double r[3];
      for (int i = 0; i < 3; ++i) r[i] = c[k][i] - alpha * a_hat[i] - beta * bg[i];
      if (dot(r, r) > limit2) return false;
    }
  }
  // The crossing of ½ nearest to the step: at the step first, then beside it.
  const int order[3] = {j, j - 1, j + 1};
  for (int a : order) {
    const double fa = coverage(a), fb = coverage(a + 1);
    if ((fa - 0.5) * (fb - 0.5) > 0.0 || fa == fb) continue;
    const double t = (a + first) + (fa - 0.5) / (fa - fb);  // from (x, y) along (dx, dy)
    *edge = {x + t * dx, y + t * dy};
    return true;
  }
  return false;
}

// Where the ellipse crosses the row (dx ≠ 0) or column (dy ≠ 0) of the crack, on the crack's
// side; as an offset t from (x, y) along (dx, dy). False when the line misses the ellipse.
bool PredictEdge(const Conic& q, int x, int y, int dx, int dy, double* t) {
  // Substitute the line into the conic: α s² + β s + γ = 0 in the moving coordinate s.
  double alpha, beta, gamma, base;
  if (dx != 0) {  // y fixed, s = x
    alpha = q.k[0];
    beta = q.k[1] * y + q.k[3];
    gamma = q.k[2] * y * y + q.k[4] * y + q.k[5];
    base = x;
  } else {  // x fixed, s = y
    alpha = q.k[2];
    beta = q.k[1] * x + q.k[4];
    gamma = q.k[0] * x * x + q.k[3] * x + q.k[5];
    base = y;
  }
  const double disc = beta * beta - 4.0 * alpha * gamma;
  if (!(disc > 0.0) || alpha == 0.0) return false;
  const double r = std::sqrt(disc);
  const double s1 = (-beta - r) / (2.0 * alpha), s2 = (-beta + r) / (2.0 * alpha);
  const int dir = dx != 0 ? dx : dy;
  const double s = dir > 0 ? std::max(s1, s2) : std::min(s1, s2);
  *t = (s - base) * dir;
  return std::isfinite(*t);
}

void Fail(DetectionStatus status, FitStatus fit, Detection* out) {
  out->found = false;
  out->status = status;
  out->fit_status = fit;
  out->u_px = out->v_px = out->semi_major_px = out->semi_minor_px = out->angle_rad = 0.0;
}

// An algebraic fit of `pts`, then iterative trimming: each round keeps the points within 3
// robust sigmas (1.4826 × the median absolute residual, at least `min_trim_px`) of the fit
// and refits, so that an occluder's edge (or a neighbouring blob merged in) does not pull
// the ellipse. Returns the points of the final fit (pts itself or scratch->inliers).
const std::vector<Point2d>* FitRobust(const std::vector<Point2d>& pts, bool robust,
                                      double min_trim_px, const FitOptions& options,
                                      BlobScratch* scratch, FitResult* fit) {
  // The consensus distance scales with the points' accuracy (crack or sub-pixel points).
  const double consensus_px = min_trim_px;
  *fit = FitEllipse(pts, options);
  if (!fit->ok() || !robust) return &pts;
  const std::vector<Point2d>* used = &pts;
  std::vector<Point2d>& in = scratch->inliers;
  std::vector<Point2d>& candidate = scratch->candidate;
  std::vector<double>& res = scratch->residuals;
  std::vector<double>& sorted = scratch->sorted;
  // Trimming cannot recover when a large part of the points is wrong (an occluder hiding a
  // cap of the ball puts its straight edge into the outline): the fit through everything is
  // then pulled so far that the wrong points look no worse than the right ones. The points
  // are grouped into 16 angular sectors around their centroid; when fewer than 90 % of them
  // are within the consensus distance T of the fit, or the points of some sector are on
  // average farther than T from it (a systematic deviation, not noise), fits that leave out
  // 2, 4 or 6 adjacent sectors (every start) are tried, and the one with the lowest MSAC
  // score Σ min(d², T²) over all points is kept.
  const double t2 = consensus_px * consensus_px;
  auto score = [&](const Conic& q) {
    double sum = 0.0;
    for (const Point2d& p : pts) {
      const double d = q.SampsonDistance(p.x, p.y);
      sum += std::min(d * d, t2);
    }
    return sum;
  };
  bool occluded = false;  // a sector was left out: trim at the consensus distance from now on
  if (pts.size() >= 20) {
    double mx = 0.0, my = 0.0;
    for (const Point2d& p : pts) mx += p.x, my += p.y;
    mx /= static_cast<double>(pts.size()), my /= static_cast<double>(pts.size());
    std::vector<std::uint8_t>& sector = scratch->sectors;
    sector.resize(pts.size());
    std::array<double, kSectors> sector_sum{};
    std::array<int, kSectors> sector_count{};
    int near = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double a = std::atan2(pts[i].y - my, pts[i].x - mx) + std::numbers::pi;
      const int k =
          std::min(kSectors - 1, static_cast<int>(a * (kSectors / (2.0 * std::numbers::pi))));
      sector[i] = static_cast<std::uint8_t>(k);
      const double d = std::abs(fit->conic.SampsonDistance(pts[i].x, pts[i].y));
      if (d <= consensus_px) ++near;
      sector_sum[static_cast<std::size_t>(k)] += std::min(d, 4.0 * consensus_px);
      ++sector_count[static_cast<std::size_t>(k)];
    }
    bool systematic = false;
    for (int k = 0; k < kSectors; ++k) {
      const int c = sector_count[static_cast<std::size_t>(k)];
      if (c >= 3 && sector_sum[static_cast<std::size_t>(k)] > consensus_px * c) systematic = true;
    }
    if (systematic || near < 0.9 * static_cast<double>(pts.size())) {
      // Candidates are only ranked, so the cheaper Halíř–Flusser solution of the same
      // criterion serves; the kept subset is refitted with the caller's method below.
      FitOptions trial_options = options;
      trial_options.method = FitMethod::kHalirFlusser;
      trial_options.compute_condition = false;  // unused, and as dear as the fit itself
      double best = score(fit->conic);
      for (int width = 2; width <= 6; width += 2) {
        for (int start = 0; start < kSectors; ++start) {
          candidate.clear();
          for (std::size_t i = 0; i < pts.size(); ++i) {
            if ((sector[i] - start + kSectors) % kSectors >= width) candidate.push_back(pts[i]);
          }
          if (candidate.size() < 10) continue;
          const FitResult trial = FitEllipse(candidate, trial_options);
          if (!trial.ok()) continue;
          const double cost = score(trial.conic);
          if (cost < best) {
            best = cost;
            *fit = trial;
            occluded = true;
          }
        }
      }
    }
  }
  for (int round = 0; round < 4; ++round) {
    // Sampson distances: first-order orthogonal distances, accurate near the curve and far
    // cheaper than the exact ones.
    res.resize(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      res[i] = std::abs(fit->conic.SampsonDistance(pts[i].x, pts[i].y));
    }
    sorted.assign(res.begin(), res.end());
    const auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
    std::nth_element(sorted.begin(), mid, sorted.end());
    // With a part of the points known to be wrong, the median is no measure of the noise.
    const double threshold =
        occluded ? consensus_px : std::max(min_trim_px, kTrimSigmas * 1.4826 * *mid);
    candidate.clear();
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (res[i] <= threshold) candidate.push_back(pts[i]);
    }
    if (candidate.size() == used->size() && !(occluded && round == 0)) break;  // converged
    if (candidate.size() < 5 || 2 * candidate.size() < pts.size()) break;      // keep this fit
    const FitResult refit = FitEllipse(candidate, options);
    if (!refit.ok()) break;
    *fit = refit;
    in.swap(candidate);
    used = &in;
  }
  return used;
}

}  // namespace

void MeasureAndFit(const BlobMask& blob, const Rect& searched, const ImageView& im,
                   const ObjectConfig& object, FitMethod method, BlobScratch* scratch,
                   Detection* out, bool* touches_window_edge) {
  *touches_window_edge = false;
  std::vector<Point2d>& pts = scratch->points;
  std::vector<Crack>& cracks = scratch->cracks;
  pts.clear();
  cracks.clear();
  std::int64_t area = 0;
  double sum_x = 0.0, sum_y = 0.0;
  int border_cracks = 0;
  const Rect image{0, 0, im.width, im.height};
  const bool subpixel = object.subpixel && im.data != nullptr;
  const Rect& b = blob.box;
  // The outline is the outer boundary: background pixels 4-connected to the outside of the
  // bounding box (the blob itself is 8-connected). Holes inside the blob — pixels of the
  // object its colour test missed — are not part of the outline.
  const int ew = b.width + 2, eh = b.height + 2;
  std::vector<std::uint8_t>& outside = scratch->outside;
  std::vector<std::int32_t>& queue = scratch->queue;
  // Per extended-box cell: 0 background not (yet) reached, 1 outside, 2 blob. The ring around
  // the box is outside; the fill then runs on inner cells only, whose four neighbours are all
  // in the array (no bounds tests, no division to recover coordinates).
  constexpr std::uint8_t kOutside = 1, kBlob = 2;
  outside.assign(static_cast<std::size_t>(ew) * static_cast<std::size_t>(eh), 0);
  queue.clear();
  std::fill(outside.begin(), outside.begin() + ew, kOutside);
  std::fill(outside.end() - ew, outside.end(), kOutside);
  for (int ey = 1; ey + 1 < eh; ++ey) {
    std::uint8_t* row =
        outside.data() + static_cast<std::size_t>(ey) * static_cast<std::size_t>(ew);
    const std::uint8_t* mask = blob.data + (ey - 1) * blob.stride;
    row[0] = row[ew - 1] = kOutside;
    for (int ex = 1; ex + 1 < ew; ++ex) {
      if (mask[ex - 1] != 0) row[ex] = kBlob;
    }
  }
  auto visit = [&](std::size_t k) {
    if (outside[k] != 0) return;
    outside[k] = kOutside;
    queue.push_back(static_cast<std::int32_t>(k));
  };
  const auto stride = static_cast<std::size_t>(ew);
  for (int ex = 1; ex + 1 < ew; ++ex) {
    visit(stride + static_cast<std::size_t>(ex));
    visit(static_cast<std::size_t>(eh - 2) * stride + static_cast<std::size_t>(ex));
  }
  for (int ey = 1; ey + 1 < eh; ++ey) {
    visit(static_cast<std::size_t>(ey) * stride + 1);
    visit(static_cast<std::size_t>(ey) * stride + stride - 2);
  }
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const auto k = static_cast<std::size_t>(queue[head]);
    visit(k - 1);
    visit(k + 1);
    visit(k - stride);
    visit(k + stride);
  }
  auto crack = [&](int x, int y, int dx, int dy) {
    const int nx = x + dx, ny = y + dy;
    const std::size_t k = static_cast<std::size_t>(ny - b.y + 1) * static_cast<std::size_t>(ew) +
                          static_cast<std::size_t>(nx - b.x + 1);
    if (outside[k] != kOutside) return;  // the blob, or a hole in it
    if (!searched.Contains(nx, ny)) {
      ++border_cracks;
      if (image.Contains(nx, ny)) *touches_window_edge = true;
      return;
    }
    Point2d p{x + 0.5 * dx, y + 0.5 * dy};
    pts.push_back(p);
    cracks.push_back({x, y, dx, dy});
  };
  for (int y = b.y; y < b.y + b.height; ++y) {
    const std::uint8_t* row = blob.data + (y - b.y) * blob.stride;
    for (int x = b.x; x < b.x + b.width; ++x) {
      if (row[x - b.x] == 0) continue;
      ++area;
      sum_x += x;
      sum_y += y;
      crack(x, y, -1, 0);
      crack(x, y, 1, 0);
      crack(x, y, 0, -1);
      crack(x, y, 0, 1);
    }
  }
  out->area_px = static_cast<std::int32_t>(area);
  out->centroid_u_px = area > 0 ? sum_x / static_cast<double>(area) : 0.0;
  out->centroid_v_px = area > 0 ? sum_y / static_cast<double>(area) : 0.0;
  out->bbox_x = b.x;
  out->bbox_y = b.y;
  out->bbox_width = b.width;
  out->bbox_height = b.height;
  const int usable = static_cast<int>(pts.size());
  out->border_fraction =
      usable + border_cracks > 0
          ? static_cast<double>(border_cracks) / static_cast<double>(usable + border_cracks)
          : 0.0;
  out->boundary_points = usable;
  out->inlier_fraction = 0.0;
  out->fit_rms_px = 0.0;
  if (area < object.min_area_px) {
    Fail(DetectionStatus::kTooSmall, FitStatus::kOk, out);
    return;
  }

  FitOptions options;
  options.method = method;
  options.compute_rms = false;  // only the final fit's is reported
  FitResult fit;
  const std::vector<Point2d>* used =
      FitRobust(pts, object.robust, kMinTrimDistancePx, options, scratch, &fit);
  if (!fit.ok()) {
    Fail(DetectionStatus::kFitFailed, fit.status, out);
    return;
  }
  int considered = usable;
  // A blob that fills little of its ellipse is not an ellipse's image (a thin streak along an
  // edge between two other colours, say); a ball cut in half by the border still fills half.
  const auto fills = [&](const Ellipse& e) {
    return static_cast<double>(area) >= kMinFill * std::numbers::pi * e.a * e.b;
  };
  if (!fills(fit.ellipse)) {
    Fail(DetectionStatus::kFitFailed, FitStatus::kNotAnEllipse, out);
    return;
  }
  Ellipse ellipse = fit.ellipse;
  // Without the second pass this is the final fit; with it, the algebraic fit is a good
  // enough prediction of where to look for the edges.
  if (object.refine && !subpixel) RefineEllipseGeometric(*used, 30, &ellipse);
  if (subpixel) {
    // Second pass, twice: the segmented blob may end inside the object where its colours
    // fade (a dark limb, a shadow), or outside it; look for each crack's edge again near
    // where the current fit says the outline crosses the crack's row or column.
    std::vector<Point2d>& snapped = scratch->snapped;
    std::vector<Point2d>& kept = scratch->kept;
    for (int round = 0; round < 2; ++round) {
      const Conic predicted = EllipseToConic(ellipse);
      snapped.clear();
      for (const Crack& c : cracks) {
        double t = 0.0;
        if (!PredictEdge(predicted, c.x, c.y, c.dx, c.dy, &t)) continue;
        if (std::abs(t - 0.5) > kMaxSnapDistancePx) continue;
        const int o = static_cast<int>(std::lround(t - 0.5));
        Point2d p;
        if (LocateEdge(im, c.x, c.y, c.dx, c.dy, o - 1, o + 1, &p)) snapped.push_back(p);
      }
      if (snapped.size() < 5) break;
      FitResult second;
      const std::vector<Point2d>* used2 =
          FitRobust(snapped, object.robust, kMinTrimDistanceSubpixelPx, options, scratch, &second);
      if (!second.ok()) break;
      kept.assign(used2->begin(), used2->end());
      used = &kept;
      considered = static_cast<int>(snapped.size());
      const Ellipse before = ellipse;
      ellipse = second.ellipse;
      if (object.refine) RefineEllipseGeometric(kept, 30, &ellipse);
      // A second round only when the first moved the outline noticeably.
      if (std::abs(ellipse.cx - before.cx) + std::abs(ellipse.cy - before.cy) +
              std::abs(ellipse.a - before.a) + std::abs(ellipse.b - before.b) <
          kSnapConvergedPx) {
        break;
      }
    }
  }
  const double box =
      std::sqrt(static_cast<double>(b.width) * b.width + static_cast<double>(b.height) * b.height);
  if (!(ellipse.a <= kMaxAxisOverBox * box + 2.0) || !fills(ellipse)) {
    Fail(DetectionStatus::kFitFailed, FitStatus::kNotAnEllipse, out);
    return;
  }
  out->found = true;
  out->status = DetectionStatus::kFound;
  out->fit_status = FitStatus::kOk;
  out->u_px = ellipse.cx;
  out->v_px = ellipse.cy;
  out->semi_major_px = ellipse.a;
  out->semi_minor_px = ellipse.b;
  out->angle_rad = ellipse.angle;
  out->boundary_points = static_cast<int>(used->size());
  out->inlier_fraction =
      considered > 0 ? static_cast<double>(used->size()) / static_cast<double>(considered) : 0.0;
  out->fit_rms_px = RmsDistance(*used, ellipse);
}

}  // namespace cubreach::vision::internal
