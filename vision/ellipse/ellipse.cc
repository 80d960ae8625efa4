#include "vision/ellipse/ellipse.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

namespace cubreach::vision {

const char* ToString(ConicKind kind) {
  switch (kind) {
    case ConicKind::kEllipse:
      return "ellipse";
    case ConicKind::kHyperbola:
      return "hyperbola";
    case ConicKind::kParabola:
      return "parabola";
    case ConicKind::kImaginary:
      return "imaginary ellipse";
    case ConicKind::kDegenerate:
      return "degenerate conic";
    case ConicKind::kNotFinite:
      return "non-finite conic";
  }
  return "?";
}

ConicKind ConicToEllipse(const Conic& conic, Ellipse* ellipse) {
  double a = conic.k[0], b = conic.k[1], c = conic.k[2], d = conic.k[3], e = conic.k[4],
         f = conic.k[5];
  for (double v : conic.k) {
    if (!std::isfinite(v)) return ConicKind::kNotFinite;
  }
  // Scale-free tests: compare the discriminant with the size of the quadratic part.
  const double q = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (!(q > 0.0)) return ConicKind::kDegenerate;
  const double disc = 4.0 * a * c - b * b;
  if (disc < -1e-14 * q * q) return ConicKind::kHyperbola;
  if (disc <= 1e-14 * q * q) return ConicKind::kParabola;
  if (a + c < 0.0) {  // make the quadratic form positive definite
    a = -a, b = -b, c = -c, d = -d, e = -e, f = -f;
  }
  const double cx = (b * e - 2.0 * c * d) / disc;
  const double cy = (b * d - 2.0 * a * e) / disc;
  const double f0 = f + 0.5 * (d * cx + e * cy);  // value at the centre
  if (!(f0 < 0.0)) return f0 == 0.0 ? ConicKind::kDegenerate : ConicKind::kImaginary;
  const double mean = 0.5 * (a + c);
  const double half_diff = std::hypot(0.5 * (a - c), 0.5 * b);
  const double l_min = mean - half_diff, l_max = mean + half_diff;
  if (!(l_min > 0.0)) return ConicKind::kParabola;
  Ellipse out;
  out.cx = cx;
  out.cy = cy;
  out.a = std::sqrt(-f0 / l_min);
  out.b = std::sqrt(-f0 / l_max);
  out.angle = 0.5 * std::atan2(-b, c - a);
  out = Canonical(out);
  if (!std::isfinite(out.cx) || !std::isfinite(out.cy) || !std::isfinite(out.a) ||
      !std::isfinite(out.b) || !(out.b > 0.0)) {
    return ConicKind::kNotFinite;
  }
  *ellipse = out;
  return ConicKind::kEllipse;
}

Conic EllipseToConic(const Ellipse& el) {
  const double c = std::cos(el.angle), s = std::sin(el.angle);
  const double ia2 = 1.0 / (el.a * el.a), ib2 = 1.0 / (el.b * el.b);
  // (p − centre)ᵀ R diag(1/a², 1/b²) Rᵀ (p − centre) = 1
  const double A = c * c * ia2 + s * s * ib2;
  const double B = 2.0 * c * s * (ia2 - ib2);
  const double C = s * s * ia2 + c * c * ib2;
  Conic conic;
  conic.k = {A,
             B,
             C,
             -2.0 * A * el.cx - B * el.cy,
             -B * el.cx - 2.0 * C * el.cy,
             A * el.cx * el.cx + B * el.cx * el.cy + C * el.cy * el.cy - 1.0};
  const double scale = 1.0 / std::sqrt(conic.Discriminant());
  for (double& v : conic.k) v *= scale;
  return conic;
}

Ellipse Canonical(Ellipse e) {
  if (e.b > e.a) {
    std::swap(e.a, e.b);
    e.angle += 0.5 * std::numbers::pi;
  }
  e.angle = std::fmod(e.angle, std::numbers::pi);
  if (e.angle < 0.0) e.angle += std::numbers::pi;
  if (e.angle >= std::numbers::pi) e.angle = 0.0;
  return e;
}

namespace {

// Root s of (r0 z0 / (s + r0))² + (z1 / (s + 1))² = 1 on the bracket where the function is
// monotone decreasing (Eberly, "Distance from a point to an ellipse", 2013): bisection made
// fast by Newton steps that stay inside the bracket.
double EberlyRoot(double r0, double z0, double z1, double g) {
  const double n0 = r0 * z0;
  double s0 = z1 - 1.0;                                  // h(s0) ≥ 0
  double s1 = g < 0.0 ? 0.0 : std::hypot(n0, z1) - 1.0;  // h(s1) ≤ 0
  // h is convex and decreasing on the bracket, and h(0) = g is small for points near the
  // ellipse: Newton from s = 0 converges in a few steps; bisection guards the rest.
  double s = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double i0 = 1.0 / (s + r0), i1 = 1.0 / (s + 1.0);
    const double q0 = n0 * i0, q1 = z1 * i1;
    const double h = q0 * q0 + q1 * q1 - 1.0;
    if (h > 0.0) {
      s0 = s;
    } else if (h < 0.0) {
      s1 = s;
    } else {
      return s;
    }
    const double dh = -2.0 * (q0 * q0 * i0 + q1 * q1 * i1);
    double next = dh < 0.0 ? s - h / dh : 0.5 * (s0 + s1);
    if (!(next > s0 && next < s1)) next = 0.5 * (s0 + s1);
    if (std::abs(next - s) <= 1e-11 * std::max(1.0, std::abs(s)) || next == s0 || next == s1) {
      return next;
    }
    s = next;
  }
  return s;
}

}  // namespace

FootPoint EllipseFrame::ClosestPoint(Point2d p) const {
  const double dx = p.x - e_.cx, dy = p.y - e_.cy;
  double X = cos_ * dx + sin_ * dy;  // ellipse frame
  double Y = -sin_ * dx + cos_ * dy;
  double e0 = e_.a, e1 = e_.b;
  const bool swapped = e1 > e0;  // Eberly's reduction wants e0 ≥ e1
  if (swapped) {
    std::swap(e0, e1);
    std::swap(X, Y);
  }
  const double y0 = std::abs(X), y1 = std::abs(Y);
  double x0 = 0.0, x1 = 0.0;
  if (y1 > 0.0) {
    if (y0 > 0.0) {
      const double z0 = y0 / e0, z1 = y1 / e1;
      const double g = z0 * z0 + z1 * z1 - 1.0;
      if (g != 0.0) {
        const double r0 = (e0 / e1) * (e0 / e1);
        const double sbar = EberlyRoot(r0, z0, z1, g);
        x0 = r0 * y0 / (sbar + r0);
        x1 = y1 / (sbar + 1.0);
      } else {
        x0 = y0;
        x1 = y1;
      }
    } else {
      x0 = 0.0;
      x1 = e1;
    }
  } else {
    const double numer0 = e0 * y0, denom0 = e0 * e0 - e1 * e1;
    if (numer0 < denom0) {
      const double xde0 = numer0 / denom0;
      x0 = e0 * xde0;
      x1 = e1 * std::sqrt(std::max(0.0, 1.0 - xde0 * xde0));
    } else {
      x0 = e0;
      x1 = 0.0;
    }
  }
  x0 = std::copysign(x0, X);
  x1 = std::copysign(x1, Y);
  // Outward normal at the foot point: gradient of x²/e0² + y²/e1².
  double nx = x0 / (e0 * e0), ny = x1 / (e1 * e1);
  const double nn = std::sqrt(nx * nx + ny * ny);
  if (nn > 0.0) {
    nx /= nn;
    ny /= nn;
  } else {
    nx = 1.0;
    ny = 0.0;
  }
  FootPoint out;
  const double rx = X - x0, ry = Y - x1;
  const double dist = std::sqrt(rx * rx + ry * ry);
  out.distance = (y0 / e0) * (y0 / e0) + (y1 / e1) * (y1 / e1) < 1.0 ? -dist : dist;
  if (swapped) {
    std::swap(x0, x1);
    std::swap(nx, ny);
  }
  out.fx = x0;
  out.fy = x1;
  out.nx = nx;
  out.ny = ny;
  return out;
}

namespace {

// kPacks registers of doubles per value, so that 2·kPacks (SSE2) or 4·kPacks (AVX) points are
// in flight and their division chains overlap. Neither instruction set has fused
// multiply-adds, so the lanes compute exactly what the scalar code does.
constexpr int kPacks = 2;
using D2 = double __attribute__((vector_size(16)));  // SSE2, the baseline
using D4 = double __attribute__((vector_size(32)));  // AVX, when the CPU has it

#define CUBREACH_LANES_INLINE inline __attribute__((always_inline))
// The helpers take and return 32-byte vectors; they are internal and inlined into the AVX
// kernel, so the ABI GCC warns about never shows. (GCC reports it at the end of the file,
// hence no pop.)
#pragma GCC diagnostic ignored "-Wpsabi"

template <typename D>
using B = decltype(D{} < D{});
template <typename D>
constexpr int kWidth = static_cast<int>(sizeof(D) / sizeof(double));

template <typename D>
struct V {
  D p[kPacks];
};
template <typename D>
struct M {
  B<D> p[kPacks];
};

// Element-wise operators; a double operand is broadcast.
template <typename D>
CUBREACH_LANES_INLINE V<D> Splat(double v) {
  D d;
  for (int k = 0; k < kWidth<D>; ++k) d[k] = v;
  V<D> r;
  for (int j = 0; j < kPacks; ++j) r.p[j] = d;
  return r;
}
#define CUBREACH_LANES_BINARY(op)                                        \
  template <typename D>                                                  \
  CUBREACH_LANES_INLINE V<D> operator op(const V<D>& a, const V<D>& b) { \
    V<D> r;                                                              \
    for (int j = 0; j < kPacks; ++j) r.p[j] = a.p[j] op b.p[j];          \
    return r;                                                            \
  }                                                                      \
  template <typename D>                                                  \
  CUBREACH_LANES_INLINE V<D> operator op(const V<D>& a, double b) {      \
    return a op Splat<D>(b);                                             \
  }                                                                      \
  template <typename D>                                                  \
  CUBREACH_LANES_INLINE V<D> operator op(double a, const V<D>& b) {      \
    return Splat<D>(a) op b;                                             \
  }
CUBREACH_LANES_BINARY(+)
CUBREACH_LANES_BINARY(-)
CUBREACH_LANES_BINARY(*)
CUBREACH_LANES_BINARY(/)
#undef CUBREACH_LANES_BINARY
template <typename D>
CUBREACH_LANES_INLINE V<D> operator-(const V<D>& a) {
  V<D> r;
  for (int j = 0; j < kPacks; ++j) r.p[j] = -a.p[j];
  return r;
}
#define CUBREACH_LANES_COMPARE(op)                                       \
  template <typename D>                                                  \
  CUBREACH_LANES_INLINE M<D> operator op(const V<D>& a, const V<D>& b) { \
    M<D> r;                                                              \
    for (int j = 0; j < kPacks; ++j) r.p[j] = a.p[j] op b.p[j];          \
    return r;                                                            \
  }
CUBREACH_LANES_COMPARE(<)
CUBREACH_LANES_COMPARE(>)
CUBREACH_LANES_COMPARE(<=)
CUBREACH_LANES_COMPARE(==)
CUBREACH_LANES_COMPARE(!=)
#undef CUBREACH_LANES_COMPARE
#define CUBREACH_LANES_LOGIC(op)                                         \
  template <typename D>                                                  \
  CUBREACH_LANES_INLINE M<D> operator op(const M<D>& a, const M<D>& b) { \
    M<D> r;                                                              \
    for (int j = 0; j < kPacks; ++j) r.p[j] = a.p[j] op b.p[j];          \
    return r;                                                            \
  }
CUBREACH_LANES_LOGIC(&)
CUBREACH_LANES_LOGIC(|)
#undef CUBREACH_LANES_LOGIC
template <typename D>
CUBREACH_LANES_INLINE M<D> operator~(const M<D>& a) {
  M<D> r;
  for (int j = 0; j < kPacks; ++j) r.p[j] = ~a.p[j];
  return r;
}
template <typename D>
CUBREACH_LANES_INLINE M<D>& operator&=(M<D>& a, const M<D>& b) {
  return a = a & b;
}
template <typename D>
CUBREACH_LANES_INLINE bool Any(const M<D>& m) {
  B<D> all = m.p[0];
  for (int j = 1; j < kPacks; ++j) all |= m.p[j];
  for (int k = 1; k < kWidth<D>; ++k) all[0] |= all[k];
  return all[0] != 0;
}
template <typename D>
CUBREACH_LANES_INLINE bool Lane(const M<D>& m, int k) {
  return m.p[k / kWidth<D>][k % kWidth<D>] != 0;
}
template <typename D>
CUBREACH_LANES_INLINE double Lane(const V<D>& v, int k) {
  return v.p[k / kWidth<D>][k % kWidth<D>];
}
template <typename D>
CUBREACH_LANES_INLINE void SetLane(V<D>* v, int k, double x) {
  v->p[k / kWidth<D>][k % kWidth<D>] = x;
}
// Lane by lane: m ? a : b.
template <typename D>
CUBREACH_LANES_INLINE V<D> Select(const M<D>& m, const V<D>& a, const V<D>& b) {
  V<D> r;
  for (int j = 0; j < kPacks; ++j) {
    r.p[j] = std::bit_cast<D>((m.p[j] & std::bit_cast<B<D>>(a.p[j])) |
                              (~m.p[j] & std::bit_cast<B<D>>(b.p[j])));
  }
  return r;
}
// std::abs and std::copysign(mag, sign): sign-bit operations.
template <typename D>
CUBREACH_LANES_INLINE V<D> Abs(const V<D>& v) {
  const B<D> sign = std::bit_cast<B<D>>(Splat<D>(-0.0).p[0]);
  V<D> r;
  for (int j = 0; j < kPacks; ++j) r.p[j] = std::bit_cast<D>(std::bit_cast<B<D>>(v.p[j]) & ~sign);
  return r;
}
template <typename D>
CUBREACH_LANES_INLINE V<D> CopySign(const V<D>& mag, const V<D>& sgn) {
  const B<D> sign = std::bit_cast<B<D>>(Splat<D>(-0.0).p[0]);
  V<D> r;
  for (int j = 0; j < kPacks; ++j) {
    r.p[j] = std::bit_cast<D>((std::bit_cast<B<D>>(mag.p[j]) & ~sign) |
                              (std::bit_cast<B<D>>(sgn.p[j]) & sign));
  }
  return r;
}
template <typename D>
CUBREACH_LANES_INLINE V<D> Sqrt(const V<D>& v) {
  V<D> r;
  for (int k = 0; k < kPacks * kWidth<D>; ++k) SetLane(&r, k, std::sqrt(Lane(v, k)));
  return r;
}
// std::max(a, b): b when a < b, else a (NaNs as std::max has them).
template <typename D>
CUBREACH_LANES_INLINE V<D> Max(const V<D>& a, const V<D>& b) {
  return Select(a < b, b, a);
}

struct FrameConstants {
  double cx, cy, cos, sin, e0, e1, r0;
  bool swapped;
};

// EllipseFrame::ClosestPoint for kPacks · kWidth<D> points, every operation of the scalar code
// lane by lane (the branches become selects; the root's loop runs until every lane has
// returned).
template <typename D>
CUBREACH_LANES_INLINE void ClosestPointsLanes(const FrameConstants& f, const Point2d* p,
                                              FootPoint* out) {
  using V = V<D>;
  using M = M<D>;
  constexpr int kLanes = kPacks * kWidth<D>;
  V px, py;
  for (int k = 0; k < kLanes; ++k) SetLane(&px, k, p[k].x), SetLane(&py, k, p[k].y);
  const V dx = px - f.cx, dy = py - f.cy;
  V X = f.cos * dx + f.sin * dy;
  V Y = (-f.sin) * dx + f.cos * dy;
  if (f.swapped) std::swap(X, Y);
  const double e0 = f.e0, e1 = f.e1;
  const V zero = Splat<D>(0.0), one = Splat<D>(1.0);
  const V y0 = Abs(X), y1 = Abs(Y);
  const M has_y1 = y1 > zero, has_y0 = y0 > zero;
  // Both coordinates non-zero: Eberly's root, unless the point is on the ellipse.
  const V z0 = y0 / e0, z1 = y1 / e1;
  const V g = z0 * z0 + z1 * z1 - 1.0;
  const M root_lanes = has_y1 & has_y0 & (g != zero);
  V sbar = zero;
  if (Any(root_lanes)) {
    const double r0 = f.r0;
    const V n0 = r0 * z0;
    V s0 = z1 - 1.0, s1 = zero;
    for (int k = 0; k < kLanes; ++k) {
      if (Lane(root_lanes, k) && !(Lane(g, k) < 0.0)) {
        SetLane(&s1, k, std::hypot(Lane(n0, k), Lane(z1, k)) - 1.0);
      }
    }
    V s = zero, result = zero;
    M active = root_lanes;
    for (int i = 0; i < 100 && Any(active); ++i) {
      const V i0 = 1.0 / (s + r0), i1 = 1.0 / (s + 1.0);
      const V q0 = n0 * i0, q1 = z1 * i1;
      const V h = q0 * q0 + q1 * q1 - 1.0;
      const M above = h > zero, below = h < zero;
      s0 = Select(active & above, s, s0);
      s1 = Select(active & below, s, s1);
      const M hit = active & ~above & ~below;  // h == 0 (or NaN): the scalar code returns s
      result = Select(hit, s, result);
      active &= ~hit;
      const V dh = -2.0 * (q0 * q0 * i0 + q1 * q1 * i1);
      const V mid = 0.5 * (s0 + s1);
      V next = Select(dh < zero, s - h / dh, mid);
      next = Select((next > s0) & (next < s1), next, mid);
      const M done =
          active & ((Abs(next - s) <= 1e-11 * Max(one, Abs(s))) | (next == s0) | (next == s1));
      result = Select(done, next, result);
      active &= ~done;
      s = Select(active, next, s);
    }
    sbar = Select(active, s, result);  // lanes out of iterations return their last s
  }
  V x0 = Select(root_lanes, (f.r0 * y0) / (sbar + f.r0), y0);
  V x1 = Select(root_lanes, y1 / (sbar + 1.0), y1);
  // y1 > 0, y0 = 0 (or NaN).
  const M no_y0 = has_y1 & ~has_y0;
  x0 = Select(no_y0, zero, x0);
  x1 = Select(no_y0, Splat<D>(e1), x1);
  // y1 = 0 (or NaN).
  const V numer0 = e0 * y0;
  const V denom0 = Splat<D>(e0 * e0 - e1 * e1);
  const M inner = numer0 < denom0;
  const V xde0 = numer0 / denom0;
  const V x0_axis = Select(inner, e0 * xde0, Splat<D>(e0));
  const V x1_axis = Select(inner, e1 * Sqrt(Max(zero, one - xde0 * xde0)), zero);
  x0 = Select(has_y1, x0, x0_axis);
  x1 = Select(has_y1, x1, x1_axis);
  x0 = CopySign(x0, X);
  x1 = CopySign(x1, Y);
  V nx = x0 / (e0 * e0), ny = x1 / (e1 * e1);
  const V nn = Sqrt(nx * nx + ny * ny);
  const M has_normal = nn > zero;
  nx = Select(has_normal, nx / nn, one);
  ny = Select(has_normal, ny / nn, zero);
  const V rx = X - x0, ry = Y - x1;
  const V dist = Sqrt(rx * rx + ry * ry);
  const V u0 = y0 / e0, u1 = y1 / e1;
  const V distance = Select(u0 * u0 + u1 * u1 < one, -dist, dist);
  if (f.swapped) {
    std::swap(x0, x1);
    std::swap(nx, ny);
  }
  for (int k = 0; k < kLanes; ++k) {
    out[k].distance = Lane(distance, k);
    out[k].fx = Lane(x0, k);
    out[k].fy = Lane(x1, k);
    out[k].nx = Lane(nx, k);
    out[k].ny = Lane(ny, k);
  }
}

// The two builds of the kernel; the AVX one is taken when the CPU (and the OS) support AVX.
void ClosestPointsSse2(const FrameConstants& f, const Point2d* p, FootPoint* out) {
  ClosestPointsLanes<D2>(f, p, out);
}
#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx"))) void ClosestPointsAvx(const FrameConstants& f, const Point2d* p,
                                                     FootPoint* out) {
  ClosestPointsLanes<D4>(f, p, out);
}
const bool kHasAvx = __builtin_cpu_supports("avx");
#endif

}  // namespace

void EllipseFrame::ClosestPoints(std::span<const Point2d> points, FootPoint* out) const {
  ClosestPointsWith(points, out, false);
}

void EllipseFrame::ClosestPointsWith(std::span<const Point2d> points, FootPoint* out,
                                     bool baseline) const {
  FrameConstants f{e_.cx, e_.cy, cos_, sin_, e_.a, e_.b, 0.0, e_.b > e_.a};
  if (f.swapped) std::swap(f.e0, f.e1);
  f.r0 = (f.e0 / f.e1) * (f.e0 / f.e1);
  void (*kernel)(const FrameConstants&, const Point2d*, FootPoint*) = ClosestPointsSse2;
  std::size_t lanes = kPacks * kWidth<D2>;
#if defined(__GNUC__) && defined(__x86_64__)
  if (kHasAvx && !baseline) kernel = ClosestPointsAvx, lanes = kPacks * kWidth<D4>;
#endif
  std::size_t i = 0;
  for (; i + lanes <= points.size(); i += lanes) kernel(f, points.data() + i, out + i);
  if (i < points.size()) {
    // The last few points, padded with copies of the last.
    constexpr std::size_t kMaxLanes = kPacks * kWidth<D4>;
    Point2d p[kMaxLanes];
    FootPoint o[kMaxLanes];
    for (std::size_t k = 0; k < lanes; ++k) p[k] = points[std::min(i + k, points.size() - 1)];
    kernel(f, p, o);
    for (std::size_t k = 0; i + k < points.size(); ++k) out[i + k] = o[k];
  }
}

}  // namespace cubreach::vision
