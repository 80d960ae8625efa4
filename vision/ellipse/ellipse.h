#pragma once

/// @file
/// Ellipses and conics in image coordinates, and the distance of a point to an ellipse.
///
/// Pixel convention (OpenCV's, shared with kinematics/camera.h): pixel (i, j) is centred on
/// (x, y) = (i, j); x (= u) to the right, y (= v) down. Angles are measured from the x axis
/// towards the y axis (clockwise on the screen), in radians.

#include <array>
#include <cmath>
#include <limits>
#include <span>

namespace cubreach::vision {

/// A point in the image [px]. Plain and trivially copyable.
struct Point2d {
  double x{0.0};
  double y{0.0};
};

/// An ellipse by its geometry.
struct Ellipse {
  double cx{0.0};     ///< centre [px]
  double cy{0.0};     ///< centre [px]
  double a{0.0};      ///< semi-major axis [px], a ≥ b > 0
  double b{0.0};      ///< semi-minor axis [px]
  double angle{0.0};  ///< of the major axis from the x axis towards y, in [0, π) [rad]

  /// The point at parametric angle t: centre + R(angle)·(a cos t, b sin t).
  Point2d PointAt(double t) const {
    const double c = std::cos(angle), s = std::sin(angle);
    const double X = a * std::cos(t), Y = b * std::sin(t);
    return {cx + c * X - s * Y, cy + s * X + c * Y};
  }
};

/// A general conic a x² + b xy + c y² + d x + e y + f = 0, coefficients in that order.
struct Conic {
  std::array<double, 6> k{};
  /// 4ac − b²: > 0 for an ellipse (real, imaginary or a point), < 0 hyperbola, 0 parabola.
  double Discriminant() const { return 4.0 * k[0] * k[2] - k[1] * k[1]; }
  double Evaluate(double x, double y) const {
    return k[0] * x * x + k[1] * x * y + k[2] * y * y + k[3] * x + k[4] * y + k[5];
  }
  /// First-order (Sampson) approximation of the distance of (x, y) to the curve [px].
  /// Inline: the robust fit evaluates it for every point of every trial.
  double SampsonDistance(double x, double y) const {
    const double f = Evaluate(x, y);
    const double gx = 2.0 * k[0] * x + k[1] * y + k[3];
    const double gy = k[1] * x + 2.0 * k[2] * y + k[4];
    const double g2 = gx * gx + gy * gy;
    if (!(g2 > 0.0)) return std::abs(f) > 0.0 ? std::numeric_limits<double>::max() : 0.0;
    return f / std::sqrt(g2);
  }
};

/// Why a conic is not a real ellipse.
enum class ConicKind { kEllipse, kHyperbola, kParabola, kImaginary, kDegenerate, kNotFinite };
const char* ToString(ConicKind kind);

/// Converts a conic to an ellipse. Returns kEllipse and fills `ellipse` only when the conic is
/// a real, non-degenerate ellipse with finite parameters.
ConicKind ConicToEllipse(const Conic& conic, Ellipse* ellipse);

/// The conic of an ellipse, scaled so that 4ac − b² = 1.
Conic EllipseToConic(const Ellipse& ellipse);

/// The closest point of an ellipse to a point, by Eberly's robust method (first-quadrant
/// reduction, root of a monotone function bracketed and solved by safeguarded Newton steps).
struct FootPoint {
  double distance{0.0};  ///< signed: < 0 inside the ellipse, > 0 outside [px]
  double nx{0.0};        ///< outward unit normal at the foot point, ellipse frame
  double ny{0.0};
  double fx{0.0};  ///< foot point in the ellipse frame (x along `a`, y along `b`):
  double fy{0.0};  ///< (a cos t, b sin t) for the foot point's parametric angle t
};

/// An ellipse with its rotation precomputed, for many distance queries.
class EllipseFrame {
 public:
  explicit EllipseFrame(const Ellipse& e)
      : e_(e), cos_(std::cos(e.angle)), sin_(std::sin(e.angle)) {}
  const Ellipse& ellipse() const { return e_; }
  double cos_angle() const { return cos_; }
  double sin_angle() const { return sin_; }
  /// Real-time safe; `a ≥ b` is not required (the axes may be in any order).
  FootPoint ClosestPoint(Point2d p) const;
  /// ClosestPoint of each of `points`, into `out` (as many), four at a time in SIMD lanes:
  /// the same operations lane by lane, so the same results to the last bit. Real-time safe.
  void ClosestPoints(std::span<const Point2d> points, FootPoint* out) const;
  /// ClosestPoints with the baseline (SSE2) build even on a CPU with AVX, for tests.
  void ClosestPointsBaselineForTesting(std::span<const Point2d> points, FootPoint* out) const {
    ClosestPointsWith(points, out, true);
  }

 private:
  void ClosestPointsWith(std::span<const Point2d> points, FootPoint* out, bool baseline) const;
  Ellipse e_;
  double cos_;
  double sin_;
};

/// The closest point of `ellipse` to `p` (see EllipseFrame for many queries).
inline FootPoint ClosestPoint(const Ellipse& ellipse, Point2d p) {
  return EllipseFrame(ellipse).ClosestPoint(p);
}

/// Sets a ≥ b (swapping and turning by π/2 if needed) and wraps the angle into [0, π).
Ellipse Canonical(Ellipse e);

}  // namespace cubreach::vision
