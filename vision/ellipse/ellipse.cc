#include "vision/ellipse/ellipse.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace cubreach::vision {

const char* ToString(ConicKind kind) {
  switch (kind) {
    case ConicKind::kEllipse: return "ellipse";
    case ConicKind::kHyperbola: return "hyperbola";
    case ConicKind::kParabola: return "parabola";
    case ConicKind::kImaginary: return "imaginary ellipse";
    case ConicKind::kDegenerate: return "degenerate conic";
    case ConicKind::kNotFinite: return "non-finite conic";
  }
  return "?";
}

double Conic::SampsonDistance(double x, double y) const {
  const double f = Evaluate(x, y);
  const double gx = 2.0 * k[0] * x + k[1] * y + k[3];
  const double gy = k[1] * x + 2.0 * k[2] * y + k[4];
  const double g2 = gx * gx + gy * gy;
  if (!(g2 > 0.0)) return std::abs(f) > 0.0 ? std::numeric_limits<double>::max() : 0.0;
  return f / std::sqrt(g2);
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
  double s0 = z1 - 1.0;                                       // h(s0) ≥ 0
  double s1 = g < 0.0 ? 0.0 : std::hypot(n0, z1) - 1.0;       // h(s1) ≤ 0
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

}  // namespace cubreach::vision
