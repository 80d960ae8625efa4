#include "vision/pipeline.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "vision/blob.h"

namespace cubreach::vision {

using internal::Rect;

namespace {

constexpr int kCells = 1 << 15;  // 32 × 32 × 32 cells of 8 × 8 × 8 colours
constexpr std::uint64_t kBytes = 0x0101010101010101ull;
// Blobs tried, largest first, until one is an ellipse.
constexpr int kMaxCandidates = 3;

inline std::uint64_t Load64(const std::uint8_t* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store64(std::uint8_t* p, std::uint64_t v) {
  std::memcpy(p, &v, sizeof v);
}

struct Run {
  std::int32_t y;
  std::int32_t x0;
  std::int32_t x1;  // inclusive
  std::int32_t parent;
};

int Radius(int open_size) {
  return (open_size - 1) / 2;
}

Rect Intersect(const Rect& a, const Rect& b) {
  const int x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const int x1 = std::min(a.x + a.width, b.x + b.width),
            y1 = std::min(a.y + a.height, b.y + b.height);
  if (x1 <= x0 || y1 <= y0) return {x0, y0, 0, 0};
  return {x0, y0, x1 - x0, y1 - y0};
}

void CheckConfig(const PipelineConfig& config) {
  if (config.objects.empty()) throw std::invalid_argument("the vision pipeline has no objects");
  if (config.objects.size() > static_cast<std::size_t>(kMaxObjects)) {
    throw std::invalid_argument(fmt::format("the vision pipeline has {} objects; at most {}",
                                            config.objects.size(), kMaxObjects));
  }
  for (std::size_t i = 0; i < config.objects.size(); ++i) {
    const ObjectConfig& o = config.objects[i];
    if (o.open_size != 1 && o.open_size != 3 && o.open_size != 5 && o.open_size != 7) {
      throw std::invalid_argument(fmt::format(
          "objects[{}] ({}): open_size is {}; expected 1, 3, 5 or 7", i, o.color, o.open_size));
    }
    if (!(o.min_likelihood >= 0.0 && o.min_likelihood < 1.0)) {
      throw std::invalid_argument(fmt::format(
          "objects[{}] ({}): min_likelihood is {}; expected [0, 1)", i, o.color, o.min_likelihood));
    }
    if (o.min_area_px < 1) {
      throw std::invalid_argument(
          fmt::format("objects[{}] ({}): min_area_px must be ≥ 1", i, o.color));
    }
  }
  if (config.max_window_growths < 0) {
    throw std::invalid_argument("max_window_growths must be ≥ 0");
  }
}

}  // namespace

struct Pipeline::Impl {
  PipelineConfig config;
  std::vector<ColorModel> models;
  std::vector<int> radius;
  // level1: per cell, the index of its block of 512 class bytes in level2. Cells whose
  // colours all classify alike share one block per class byte, so that every lookup takes
  // the same two steps (no branch to mispredict where pixels cross cell kinds).
  std::vector<std::uint16_t> level1;
  std::vector<std::uint8_t> level2;
  int mixed_cells{0};

  // Per-image buffers, grown to the image size and then reused.
  int width{0}, height{0};
  std::vector<std::uint8_t> labels;  // width × height class bytes
  std::vector<std::uint8_t> tmp;     // morphology rows, padded
  std::vector<std::uint8_t> line;    // one padded row
  std::array<std::vector<Run>, kMaxObjects> runs;
  std::vector<std::int64_t> area;
  std::vector<std::uint8_t> blob;
  internal::BlobScratch scratch;
  std::array<Rect, kMaxObjects> searched{};  // last region of each object (for LastMask)

  std::uint8_t Classify(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
    return ClassifyWith(level1.data(), level2.data(), b, g, r);
  }
  static std::uint8_t ClassifyWith(const std::uint16_t* l1, const std::uint8_t* l2, std::uint8_t b,
                                   std::uint8_t g, std::uint8_t r) {
    const std::uint16_t e =
        l1[static_cast<std::size_t>(((b >> 3) << 10) | ((g >> 3) << 5) | (r >> 3))];
    return l2[(static_cast<std::size_t>(e) << 9) |
              static_cast<std::size_t>(((b & 7) << 6) | ((g & 7) << 3) | (r & 7))];
  }

  void BuildTable();
  void Resize(int w, int h);
  void ClassifyRegion(const cv::Mat& bgr, const Rect& e, std::uint8_t bits, bool overwrite);
  void Morphology(const Rect& e, std::uint8_t apply, bool erode);
  void ExtractRuns(const Rect& r, std::uint8_t bits);
  void DetectObject(int i, const Rect& searched_region, const internal::ImageView& image,
                    Detection* out, bool* touches_edge);
  void ProcessRegion(const cv::Mat& bgr, const Rect& region, std::uint8_t bits, bool full_image,
                     EyeDetections* out, std::array<bool, kMaxObjects>* touches);
};

void Pipeline::Impl::BuildTable() {
  // The per-object decision as a function of (H, S) and of V, obtained from OpenCV itself:
  // back-projection and threshold of every (H, S) at an in-range V, and of every V.
  std::vector<std::uint8_t> hs_bits(256 * 256, 0), v_bits(256, 0);
  cv::Mat all_hs(256, 256, CV_8UC3), all_v(1, 256, CV_8UC3), bp, th;
  for (std::size_t i = 0; i < models.size(); ++i) {
    const ColorModel& m = models[i];
    const auto bit = static_cast<std::uint8_t>(1u << i);
    for (int h = 0; h < 256; ++h) {
      for (int s = 0; s < 256; ++s) {
        all_hs.at<cv::Vec3b>(h, s) = {static_cast<std::uint8_t>(h), static_cast<std::uint8_t>(s),
                                      static_cast<std::uint8_t>(m.value_min)};
      }
    }
    BackProject(all_hs, m, &bp);
    cv::threshold(bp, th, 255.0 * config.objects[i].min_likelihood, 255, cv::THRESH_BINARY);
    for (int h = 0; h < 256; ++h) {
      for (int s = 0; s < 256; ++s) {
        if (th.at<std::uint8_t>(h, s) != 0) hs_bits[static_cast<std::size_t>(h * 256 + s)] |= bit;
      }
    }
    ColorModel ones = m;
    std::fill(ones.histogram.begin(), ones.histogram.end(), 1.0f);
    for (int v = 0; v < 256; ++v) all_v.at<cv::Vec3b>(0, v) = {0, 0, static_cast<std::uint8_t>(v)};
    BackProject(all_v, ones, &bp);
    for (int v = 0; v < 256; ++v) {
      if (bp.at<std::uint8_t>(0, v) != 0) v_bits[static_cast<std::size_t>(v)] |= bit;
    }
  }
  // Every 24-bit colour through cvtColor, one 8 × 8 × 8 cell per row of 512 pixels.
  level1.assign(kCells, 0);
  level2.clear();
  mixed_cells = 0;
  std::array<int, 256> uniform_block;  // per class byte, its shared block (-1: none yet)
  uniform_block.fill(-1);
  cv::Mat chunk(1024, 512, CV_8UC3), hsv;
  std::array<std::uint8_t, 512> cell{};
  for (int b_hi = 0; b_hi < 32; ++b_hi) {
    for (int c = 0; c < 1024; ++c) {
      const int g_hi = c >> 5, r_hi = c & 31;
      cv::Vec3b* row = chunk.ptr<cv::Vec3b>(c);
      for (int lo = 0; lo < 512; ++lo) {
        row[lo] = {static_cast<std::uint8_t>((b_hi << 3) | (lo >> 6)),
                   static_cast<std::uint8_t>((g_hi << 3) | ((lo >> 3) & 7)),
                   static_cast<std::uint8_t>((r_hi << 3) | (lo & 7))};
      }
    }
    cv::cvtColor(chunk, hsv, cv::COLOR_BGR2HSV);
    for (int c = 0; c < 1024; ++c) {
      const cv::Vec3b* row = hsv.ptr<cv::Vec3b>(c);
      bool uniform = true;
      for (int lo = 0; lo < 512; ++lo) {
        cell[static_cast<std::size_t>(lo)] = static_cast<std::uint8_t>(
            hs_bits[static_cast<std::size_t>(row[lo][0] * 256 + row[lo][1])] & v_bits[row[lo][2]]);
        uniform = uniform && cell[static_cast<std::size_t>(lo)] == cell[0];
      }
      const std::size_t index = static_cast<std::size_t>((b_hi << 10) | c);
      int& shared = uniform_block[cell[0]];
      if (uniform && shared >= 0) {
        level1[index] = static_cast<std::uint16_t>(shared);
        continue;
      }
      // At most 32768 cells + 256 shared blocks: the index fits 16 bits.
      const auto block = static_cast<int>(level2.size() / cell.size());
      level1[index] = static_cast<std::uint16_t>(block);
      level2.insert(level2.end(), cell.begin(), cell.end());
      if (uniform) {
        shared = block;
      } else {
        ++mixed_cells;
      }
    }
  }
  level2.shrink_to_fit();
}

void Pipeline::Impl::Resize(int w, int h) {
  if (w == width && h == height) return;
  width = w;
  height = h;
  labels.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
  const std::size_t padded = static_cast<std::size_t>((w + 7) / 8 * 8 + 16);
  tmp.assign(padded * static_cast<std::size_t>(h), 0);
  line.assign(padded + 16, 0);
  searched.fill({});
}

void Pipeline::Impl::ClassifyRegion(const cv::Mat& bgr, const Rect& e, std::uint8_t bits,
                                    bool overwrite) {
  // The tables' pointers in locals: stores through uint8_t* could alias the vectors' own.
  const std::uint16_t* l1 = level1.data();
  const std::uint8_t* l2 = level2.data();
  for (int y = e.y; y < e.y + e.height; ++y) {
    const std::uint8_t* src = bgr.ptr<std::uint8_t>(y) + 3 * e.x;
    std::uint8_t* dst =
        labels.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + e.x;
    if (overwrite) {
      for (int x = 0; x < e.width; ++x, src += 3) {
        dst[x] = ClassifyWith(l1, l2, src[0], src[1], src[2]) & bits;
      }
    } else {
      const auto keep = static_cast<std::uint8_t>(~bits);
      for (int x = 0; x < e.width; ++x, src += 3) {
        dst[x] = static_cast<std::uint8_t>((dst[x] & keep) |
                                           (ClassifyWith(l1, l2, src[0], src[1], src[2]) & bits));
      }
    }
  }
}

// One 3 × 3 erosion (AND) or dilation (OR) of the bits in `apply` over region `e`, separably,
// eight pixels per 64-bit operation. Outside `e` counts as set for erosion and clear for
// dilation, OpenCV's default border for morphology; `e` ends at the image border or far
// enough inside it (the margin) for that not to matter.
void Pipeline::Impl::Morphology(const Rect& e, std::uint8_t apply, bool erode) {
  const std::size_t stride = static_cast<std::size_t>((width + 7) / 8 * 8 + 16);
  const std::uint8_t border = erode ? 0xff : 0x00;
  const std::uint64_t a = kBytes * apply, not_a = ~a;
  const int n = e.width;
  // Horizontal pass: labels → tmp.
  for (int y = 0; y < e.height; ++y) {
    const std::uint8_t* src =
        labels.data() + static_cast<std::size_t>(e.y + y) * static_cast<std::size_t>(width) + e.x;
    std::uint8_t* l = line.data();
    l[0] = border;
    std::memcpy(l + 1, src, static_cast<std::size_t>(n));
    std::memset(l + 1 + n, border, 9);
    std::uint8_t* out = tmp.data() + static_cast<std::size_t>(y) * stride;
    for (int x = 0; x < n; x += 8) {
      const std::uint64_t left = Load64(l + x), mid = Load64(l + x + 1), right = Load64(l + x + 2);
      Store64(out + x, erode ? (mid & (not_a | (left & right))) : (mid | (a & (left | right))));
    }
  }
  // Vertical pass: tmp → labels (whole words inside the row, then the tail byte by byte, so
  // that pixels right of the region are not touched).
  const std::uint64_t edge = erode ? ~0ull : 0ull;
  for (int y = 0; y < e.height; ++y) {
    const std::uint8_t* mid = tmp.data() + static_cast<std::size_t>(y) * stride;
    const std::uint8_t* up = y > 0 ? mid - stride : nullptr;
    const std::uint8_t* down = y + 1 < e.height ? mid + stride : nullptr;
    std::uint8_t* dst =
        labels.data() + static_cast<std::size_t>(e.y + y) * static_cast<std::size_t>(width) + e.x;
    int x = 0;
    for (; x + 8 <= n; x += 8) {
      const std::uint64_t m = Load64(mid + x);
      const std::uint64_t u = up ? Load64(up + x) : edge, d = down ? Load64(down + x) : edge;
      Store64(dst + x, erode ? (m & (not_a | (u & d))) : (m | (a & (u | d))));
    }
    for (; x < n; ++x) {
      const std::uint8_t m = mid[x];
      const std::uint8_t u = up ? up[x] : border, d = down ? down[x] : border;
      dst[x] = erode ? static_cast<std::uint8_t>(m & (~apply | (u & d)))
                     : static_cast<std::uint8_t>(m | (apply & (u | d)));
    }
  }
}

void Pipeline::Impl::ExtractRuns(const Rect& r, std::uint8_t bits) {
  for (int b = 0; b < kMaxObjects; ++b) {
    if (bits & (1u << b)) runs[static_cast<std::size_t>(b)].clear();
  }
  const std::uint64_t bits64 = kBytes * bits;
  std::array<std::int32_t, kMaxObjects> start{};
  const int end = r.x + r.width;
  for (int y = r.y; y < r.y + r.height; ++y) {
    const std::uint8_t* row =
        labels.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width);
    std::uint8_t prev = 0;
    int x = r.x;
    while (x < end) {
      // Skip eight pixels at a time while nothing changes.
      const std::uint64_t same = kBytes * prev;
      while (x + 8 <= end && (Load64(row + x) & bits64) == same) x += 8;
      if (x >= end) break;
      const auto cur = static_cast<std::uint8_t>(row[x] & bits);
      if (cur != prev) {
        const auto diff = static_cast<std::uint8_t>(cur ^ prev);
        for (unsigned d = diff; d != 0; d &= d - 1) {
          const int b = std::countr_zero(d);
          if (cur & (1u << b)) {
            start[static_cast<std::size_t>(b)] = x;
          } else {
            runs[static_cast<std::size_t>(b)].push_back(
                {y, start[static_cast<std::size_t>(b)], x - 1, 0});
          }
        }
        prev = cur;
      }
      ++x;
    }
    for (unsigned d = prev; d != 0; d &= d - 1) {
      const int b = std::countr_zero(d);
      runs[static_cast<std::size_t>(b)].push_back(
          {y, start[static_cast<std::size_t>(b)], end - 1, 0});
    }
  }
}

namespace {

std::int32_t Find(std::vector<Run>& runs, std::int32_t i) {
  while (runs[static_cast<std::size_t>(i)].parent != i) {
    Run& r = runs[static_cast<std::size_t>(i)];
    r.parent = runs[static_cast<std::size_t>(r.parent)].parent;  // path halving
    i = r.parent;
  }
  return i;
}

void Union(std::vector<Run>& runs, std::int32_t a, std::int32_t b) {
  a = Find(runs, a);
  b = Find(runs, b);
  if (a == b) return;
  // The smaller index stays the root: it is the component's first run in raster order.
  if (a < b) {
    runs[static_cast<std::size_t>(b)].parent = a;
  } else {
    runs[static_cast<std::size_t>(a)].parent = b;
  }
}

}  // namespace

void Pipeline::Impl::DetectObject(int i, const Rect& region, const internal::ImageView& image,
                                  Detection* out, bool* touches_edge) {
  *touches_edge = false;
  std::vector<Run>& rs = runs[static_cast<std::size_t>(i)];
  const auto n = static_cast<std::int32_t>(rs.size());
  if (n == 0) {
    *out = Detection{};
    out->status = DetectionStatus::kNoPixels;
    return;
  }
  for (std::int32_t k = 0; k < n; ++k) rs[static_cast<std::size_t>(k)].parent = k;
  // Union-find over overlapping runs of adjacent rows (8-connectivity).
  std::int32_t prev_begin = 0, prev_end = 0, cur = 0;
  while (cur < n) {
    const std::int32_t y = rs[static_cast<std::size_t>(cur)].y;
    std::int32_t cur_end = cur;
    while (cur_end < n && rs[static_cast<std::size_t>(cur_end)].y == y) ++cur_end;
    if (prev_end > prev_begin && rs[static_cast<std::size_t>(prev_begin)].y == y - 1) {
      std::int32_t p = prev_begin, c = cur;
      while (p < prev_end && c < cur_end) {
        const Run& pr = rs[static_cast<std::size_t>(p)];
        const Run& cr = rs[static_cast<std::size_t>(c)];
        if (pr.x0 <= cr.x1 + 1 && cr.x0 <= pr.x1 + 1) Union(rs, p, c);
        if (pr.x1 < cr.x1) {
          ++p;
        } else {
          ++c;
        }
      }
    }
    prev_begin = cur;
    prev_end = cur_end;
    cur = cur_end;
  }
  area.assign(static_cast<std::size_t>(n), 0);
  for (std::int32_t k = 0; k < n; ++k) {
    const Run& r = rs[static_cast<std::size_t>(k)];
    area[static_cast<std::size_t>(Find(rs, k))] += r.x1 - r.x0 + 1;
  }
  // The largest blobs (ties: the one whose first run comes first), tried in turn until one
  // is an ellipse: a thin streak of the colour along the edge between two other colours may
  // be larger than a small marker.
  std::array<std::int32_t, kMaxCandidates> candidates;
  candidates.fill(-1);
  for (std::int32_t k = 0; k < n; ++k) {
    if (Find(rs, k) != k) continue;  // roots only
    std::int32_t c = k;
    for (std::size_t slot = 0; slot < candidates.size() && c >= 0; ++slot) {
      const std::int32_t held = candidates[slot];
      if (held < 0 || area[static_cast<std::size_t>(c)] > area[static_cast<std::size_t>(held)]) {
        candidates[slot] = c;
        c = held;
      }
    }
  }
  Detection first;
  bool first_touches = false;
  for (std::size_t slot = 0; slot < candidates.size() && candidates[slot] >= 0; ++slot) {
    const std::int32_t best = candidates[slot];
    // Bounding box and mask of the component.
    int x0 = width, y0 = height, x1 = -1, y1 = -1;
    for (std::int32_t k = best; k < n; ++k) {
      const Run& r = rs[static_cast<std::size_t>(k)];
      if (Find(rs, k) != best) continue;
      x0 = std::min(x0, static_cast<int>(r.x0)), x1 = std::max(x1, static_cast<int>(r.x1));
      y0 = std::min(y0, static_cast<int>(r.y)), y1 = std::max(y1, static_cast<int>(r.y));
    }
    const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
    blob.assign(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh), 0);
    for (std::int32_t k = best; k < n; ++k) {
      const Run& r = rs[static_cast<std::size_t>(k)];
      if (Find(rs, k) != best) continue;
      std::memset(blob.data() + static_cast<std::size_t>(r.y - y0) * static_cast<std::size_t>(bw) +
                      (r.x0 - x0),
                  1, static_cast<std::size_t>(r.x1 - r.x0 + 1));
    }
    internal::BlobMask mask{blob.data(), bw, Rect{x0, y0, bw, bh}};
    MeasureAndFit(mask, region, image, config.objects[static_cast<std::size_t>(i)], config.method,
                  &scratch, out, touches_edge);
    if (out->found || out->status == DetectionStatus::kTooSmall) return;
    if (slot == 0) first = *out, first_touches = *touches_edge;
  }
  *out = first;  // none is an ellipse: report the largest
  *touches_edge = first_touches;
}

void Pipeline::Impl::ProcessRegion(const cv::Mat& bgr, const Rect& region, std::uint8_t bits,
                                   bool full_image, EyeDetections* out,
                                   std::array<bool, kMaxObjects>* touches) {
  int k_max = 0;
  for (int i = 0; i < static_cast<int>(models.size()); ++i) {
    if (bits & (1u << i)) k_max = std::max(k_max, radius[static_cast<std::size_t>(i)]);
  }
  const Rect image{0, 0, width, height};
  // The opening at distance ≥ 2k from the margin's edge is exact: erosion needs k pixels
  // around, the dilation k more.
  const int m = 2 * k_max;
  const Rect e = Intersect(
      image, Rect{region.x - m, region.y - m, region.width + 2 * m, region.height + 2 * m});
  ClassifyRegion(bgr, e, bits, full_image);
  for (int pass = 1; pass <= k_max; ++pass) {
    std::uint8_t apply = 0;
    for (int i = 0; i < static_cast<int>(models.size()); ++i) {
      if ((bits & (1u << i)) && radius[static_cast<std::size_t>(i)] >= pass)
        apply |= static_cast<std::uint8_t>(1u << i);
    }
    Morphology(e, apply, true);
  }
  for (int pass = 1; pass <= k_max; ++pass) {
    std::uint8_t apply = 0;
    for (int i = 0; i < static_cast<int>(models.size()); ++i) {
      if ((bits & (1u << i)) && radius[static_cast<std::size_t>(i)] >= pass)
        apply |= static_cast<std::uint8_t>(1u << i);
    }
    Morphology(e, apply, false);
  }
  ExtractRuns(region, bits);
  const internal::ImageView view{bgr.ptr<std::uint8_t>(), bgr.step[0], width, height};
  for (int i = 0; i < static_cast<int>(models.size()); ++i) {
    if ((bits & (1u << i)) == 0) continue;
    searched[static_cast<std::size_t>(i)] = region;
    bool touches_edge = false;
    DetectObject(i, region, view, &out->objects[static_cast<std::size_t>(i)], &touches_edge);
    (*touches)[static_cast<std::size_t>(i)] = touches_edge;
  }
}

Pipeline::Pipeline(const ColorDatabase& db, PipelineConfig config)
    : impl_(std::make_unique<Impl>()) {
  CheckConfig(config);
  impl_->config = std::move(config);
  for (const ObjectConfig& o : impl_->config.objects) {
    impl_->models.push_back(db.Get(o.color));
    impl_->radius.push_back(Radius(o.open_size));
  }
  impl_->BuildTable();
}

Pipeline::~Pipeline() = default;
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;

const PipelineConfig& Pipeline::config() const {
  return impl_->config;
}
int Pipeline::num_objects() const {
  return static_cast<int>(impl_->models.size());
}
const std::vector<ColorModel>& Pipeline::models() const {
  return impl_->models;
}

std::uint8_t Pipeline::Classify(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  return impl_->Classify(b, g, r);
}

double Pipeline::mixed_cell_fraction() const {
  return static_cast<double>(impl_->mixed_cells) / kCells;
}

void Pipeline::Detect(const cv::Mat& bgr, std::span<const SearchWindow> windows,
                      EyeDetections* out) {
  Impl& d = *impl_;
  const int n = num_objects();
  out->num_objects = n;
  for (int i = n; i < kMaxObjects; ++i) out->objects[static_cast<std::size_t>(i)] = Detection{};
  if (bgr.empty() || bgr.type() != CV_8UC3 || bgr.dims != 2) {
    for (int i = 0; i < n; ++i) {
      out->objects[static_cast<std::size_t>(i)] = Detection{};
      out->objects[static_cast<std::size_t>(i)].status = DetectionStatus::kBadImage;
    }
    return;
  }
  d.Resize(bgr.cols, bgr.rows);
  const Rect image{0, 0, bgr.cols, bgr.rows};
  auto windowed = [&](int i) {
    return !windows.empty() && static_cast<std::size_t>(i) < windows.size() &&
           windows[static_cast<std::size_t>(i)].enabled;
  };
  std::uint8_t full_bits = 0;
  for (int i = 0; i < n; ++i) {
    if (!windowed(i)) full_bits |= static_cast<std::uint8_t>(1u << i);
  }
  std::array<bool, kMaxObjects> touches{};
  // The whole-image pass rewrites every class byte (the windows' bits are then set inside
  // their windows only).
  // Without it the class bytes keep stale bits, which nothing reads: a windowed object's bit
  // is rewritten over its window and margin before the opening and the runs look at it.
  if (full_bits != 0) d.ProcessRegion(bgr, image, full_bits, true, out, &touches);
  for (int i = 0; i < n; ++i) {
    if (!windowed(i)) {
      out->objects[static_cast<std::size_t>(i)].window_used = false;
      continue;
    }
    const SearchWindow& w = windows[static_cast<std::size_t>(i)];
    Rect r = Intersect(image, Rect{w.x, w.y, w.width, w.height});
    Detection& det = out->objects[static_cast<std::size_t>(i)];
    if (r.width == 0 || r.height == 0) {
      det = Detection{};
      det.status = DetectionStatus::kNoPixels;
      det.window_used = true;
      d.searched[static_cast<std::size_t>(i)] = r;
      continue;
    }
    const auto bit = static_cast<std::uint8_t>(1u << i);
    for (int growth = 0;; ++growth) {
      const bool whole = r.x == 0 && r.y == 0 && r.width == image.width && r.height == image.height;
      d.ProcessRegion(bgr, r, bit, false, out, &touches);
      if (!touches[static_cast<std::size_t>(i)] || whole) break;
      if (growth >= d.config.max_window_growths) {
        r = image;  // last resort: the whole image
      } else {
        r = Intersect(image,
                      Rect{r.x - r.width / 2, r.y - r.height / 2, 2 * r.width, 2 * r.height});
      }
    }
    det.window_used = true;
  }
}

void Pipeline::Detect(const hal::StereoFrame& frame, const std::array<EyeWindows, 2>* windows,
                      StereoDetections* out) {
  for (int e = 0; e < 2; ++e) {
    const auto eye = static_cast<hal::Eye>(e);
    EyeDetections& dets = out->eye(eye);
    if (windows != nullptr) {
      Detect(frame.image(eye), (*windows)[static_cast<std::size_t>(e)], &dets);
    } else {
      Detect(frame.image(eye), &dets);
    }
    dets.capture_ns = eye == hal::Eye::kLeft ? frame.left_capture_ns : frame.right_capture_ns;
    dets.sequence = frame.sequence;
  }
  out->sequence = frame.sequence;
}

cv::Mat Pipeline::LastMask(int i) const {
  const Impl& d = *impl_;
  cv::Mat mask = cv::Mat::zeros(d.height, d.width, CV_8UC1);
  if (i < 0 || i >= num_objects()) return mask;
  const Rect& r = d.searched[static_cast<std::size_t>(i)];
  const auto bit = static_cast<std::uint8_t>(1u << i);
  for (int y = r.y; y < r.y + r.height; ++y) {
    const std::uint8_t* src =
        d.labels.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(d.width);
    std::uint8_t* dst = mask.ptr<std::uint8_t>(y);
    for (int x = r.x; x < r.x + r.width; ++x) dst[x] = (src[x] & bit) ? 255 : 0;
  }
  return mask;
}

// ---------------------------------------------------------------------------------------------

void DetectReference(const cv::Mat& bgr, std::span<const ColorModel> models,
                     const PipelineConfig& config, EyeDetections* out,
                     std::vector<cv::Mat>* masks) {
  CheckConfig(config);
  if (models.size() != config.objects.size()) {
    throw std::invalid_argument("DetectReference: one colour model per object is needed");
  }
  const int n = static_cast<int>(models.size());
  *out = EyeDetections{};
  out->num_objects = n;
  if (masks != nullptr) masks->assign(static_cast<std::size_t>(n), cv::Mat());
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    for (int i = 0; i < n; ++i)
      out->objects[static_cast<std::size_t>(i)].status = DetectionStatus::kBadImage;
    return;
  }
  cv::Mat hsv, bp, mask, labels, stats, centroids;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);  // one colour conversion for every object
  internal::BlobScratch scratch;
  const Rect image{0, 0, bgr.cols, bgr.rows};
  for (int i = 0; i < n; ++i) {
    const ObjectConfig& o = config.objects[static_cast<std::size_t>(i)];
    Detection& det = out->objects[static_cast<std::size_t>(i)];
    BackProject(hsv, models[static_cast<std::size_t>(i)], &bp);
    cv::threshold(bp, mask, 255.0 * o.min_likelihood, 255, cv::THRESH_BINARY);
    if (o.open_size > 1) {
      cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                       cv::getStructuringElement(cv::MORPH_RECT, {o.open_size, o.open_size}));
    }
    if (masks != nullptr) (*masks)[static_cast<std::size_t>(i)] = mask.clone();
    const int count = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    if (count <= 1) {
      det.status = DetectionStatus::kNoPixels;
      continue;
    }
    // The largest components (among equals, the one whose first pixel comes first in raster
    // order), tried in turn until one is an ellipse.
    std::vector<int> first(static_cast<std::size_t>(count), -1);
    for (int y = 0, k = 0; y < labels.rows; ++y) {
      const int* row = labels.ptr<int>(y);
      for (int x = 0; x < labels.cols; ++x, ++k) {
        if (row[x] > 0 && first[static_cast<std::size_t>(row[x])] < 0)
          first[static_cast<std::size_t>(row[x])] = k;
      }
    }
    std::vector<int> order;
    for (int l = 1; l < count; ++l) order.push_back(l);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      const int aa = stats.at<int>(a, cv::CC_STAT_AREA), ab = stats.at<int>(b, cv::CC_STAT_AREA);
      return aa != ab ? aa > ab
                      : first[static_cast<std::size_t>(a)] < first[static_cast<std::size_t>(b)];
    });
    Detection largest;
    for (std::size_t slot = 0;
         slot < order.size() && slot < static_cast<std::size_t>(kMaxCandidates); ++slot) {
      const int best = order[slot];
      const Rect box{stats.at<int>(best, cv::CC_STAT_LEFT), stats.at<int>(best, cv::CC_STAT_TOP),
                     stats.at<int>(best, cv::CC_STAT_WIDTH),
                     stats.at<int>(best, cv::CC_STAT_HEIGHT)};
      cv::Mat component = labels(cv::Rect(box.x, box.y, box.width, box.height)) == best;
      internal::BlobMask blob{component.ptr<std::uint8_t>(), static_cast<int>(component.step[0]),
                              box};
      bool touches = false;
      const internal::ImageView view{bgr.ptr<std::uint8_t>(), bgr.step[0], bgr.cols, bgr.rows};
      MeasureAndFit(blob, image, view, o, config.method, &scratch, &det, &touches);
      if (det.found || det.status == DetectionStatus::kTooSmall) break;
      if (slot == 0) largest = det;
      det = largest;
    }
  }
}

}  // namespace cubreach::vision
