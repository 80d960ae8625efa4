// The three direct fitters share the scatter matrix S = DᵀD (D has rows [x², xy, y², x, y, 1])
// and the constraint 4ac − b² = 1 (θᵀCθ = 1). They differ in how they solve Sθ = λCθ:
//  - EDFE (Maini 2006): data normalised into [−1, 1]² first; S = V Λ Vᵀ; with W = V Λ^-½ the
//    pencil becomes the symmetric problem WᵀCW y = (1/λ) y whose single positive eigenvalue
//    is the ellipse (Sylvester's law of inertia: C has one positive eigenvalue). When S is so
//    ill-conditioned that Λ^-½ cannot be formed (points exactly on a conic), Maini's
//    perturb-and-average is applied: known Gaussian noise is added, the fit repeated and the
//    coefficient vectors averaged.
//  - B2AC (Fitzgibbon et al. 1999): the published eig(S, C) on raw coordinates.
//  - Halíř & Flusser 1998: the published reduced 3 × 3 problem on raw coordinates.

#include "vision/ellipse/fit.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

namespace cubreach::vision {

const char* ToString(FitMethod method) {
  switch (method) {
    case FitMethod::kEdfe:
      return "edfe";
    case FitMethod::kB2ac:
      return "b2ac";
    case FitMethod::kHalirFlusser:
      return "halir-flusser";
  }
  return "?";
}

const char* ToString(FitStatus status) {
  switch (status) {
    case FitStatus::kOk:
      return "ok";
    case FitStatus::kTooFewPoints:
      return "too few points";
    case FitStatus::kNonFinite:
      return "non-finite coordinate";
    case FitStatus::kCollinear:
      return "collinear points";
    case FitStatus::kUnderdetermined:
      return "points do not determine a conic";
    case FitStatus::kNotAnEllipse:
      return "the points lie on a conic that is not an ellipse";
    case FitStatus::kNoSolution:
      return "no elliptic solution of the eigenproblem";
    case FitStatus::kImprecise:
      return "coordinates too large for the points' spread";
  }
  return "?";
}

std::string DescribeFailure(const FitResult& r) {
  switch (r.status) {
    case FitStatus::kOk:
      return "ok";
    case FitStatus::kTooFewPoints:
      return fmt::format("too few points ({}; at least 5 are needed)", r.num_points);
    case FitStatus::kNonFinite:
      return "a coordinate is not a finite number (or beyond ±1e15)";
    case FitStatus::kCollinear:
      return fmt::format("the {} points are collinear (or all the same point)", r.num_points);
    case FitStatus::kUnderdetermined:
      return fmt::format(
          "the {} points do not determine a single conic (fewer than 5 distinct points?)",
          r.num_points);
    case FitStatus::kNotAnEllipse:
      return "the points lie on a hyperbola, a parabola or a pair of lines, not on an ellipse";
    case FitStatus::kNoSolution:
      return fmt::format(
          "the eigenproblem has no elliptic solution (cond(S) = {:.3g}); try --method edfe",
          r.condition_number);
    case FitStatus::kImprecise:
      return "the coordinates are too large for the points' spread to be fitted in double "
             "precision (beyond a millionth of it resolved; for b2ac and halir-flusser, which "
             "work on raw coordinates, beyond 500 times it from the origin): subtract their "
             "common offset first";
  }
  return "?";
}

namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

Matrix6d ConstraintMatrix() {
  Matrix6d c = Matrix6d::Zero();
  c(0, 2) = c(2, 0) = 2.0;
  c(1, 1) = -1.0;
  return c;
}

double ConstraintValue(const Vector6d& t) {
  return 4.0 * t(0) * t(2) - t(1) * t(1);
}

constexpr double kMaxCoordinate = 1e15;
// The finest fraction of the points' half-range that the coordinates must resolve.
constexpr double kMinResolution = 1e-6;
// How far from the origin, in half-ranges of the points, the raw-coordinate methods may be.
constexpr double kMaxRawCoordinateRatio = 500.0;

// x̂ = (x − mx)/sx: Maini §3.1 (the midrange and half-range of the data).
struct Normalisation {
  double mx{0.0}, my{0.0}, sx{1.0}, sy{1.0};
  static Normalisation Identity() { return {}; }
};

// Validates the points; fills the Maini normalisation of the data.
FitStatus CheckPoints(std::span<const Point2d> pts, Normalisation* norm) {
  if (pts.size() < 5) return FitStatus::kTooFewPoints;
  double min_x = pts[0].x, max_x = pts[0].x, min_y = pts[0].y, max_y = pts[0].y;
  double mean_x = 0.0, mean_y = 0.0;
  for (const Point2d& p : pts) {
    // Beyond ±1e15 the fourth powers in the scatter matrix lose all precision (and overflow
    // further out); no image has such coordinates.
    if (!(std::abs(p.x) <= kMaxCoordinate) || !(std::abs(p.y) <= kMaxCoordinate)) {
      return FitStatus::kNonFinite;
    }
    min_x = std::min(min_x, p.x), max_x = std::max(max_x, p.x);
    min_y = std::min(min_y, p.y), max_y = std::max(max_y, p.y);
    mean_x += p.x, mean_y += p.y;
  }
  const double n = static_cast<double>(pts.size());
  mean_x /= n, mean_y /= n;
  norm->mx = 0.5 * (min_x + max_x);
  norm->my = 0.5 * (min_y + max_y);
  norm->sx = 0.5 * (max_x - min_x);
  norm->sy = 0.5 * (max_y - min_y);
  if (!(norm->sx > 0.0) || !(norm->sy > 0.0)) return FitStatus::kCollinear;
  // Collinearity, scale-free: the spread across the principal direction against the spread
  // along it, in coordinates scaled by the ranges.
  double cxx = 0.0, cxy = 0.0, cyy = 0.0;
  for (const Point2d& p : pts) {
    const double dx = (p.x - mean_x) / norm->sx, dy = (p.y - mean_y) / norm->sy;
    cxx += dx * dx, cxy += dx * dy, cyy += dy * dy;
  }
  const double mean = 0.5 * (cxx + cyy);
  const double half = std::hypot(0.5 * (cxx - cyy), cxy);
  const double l_small = std::max(0.0, mean - half), l_big = mean + half;
  if (!(l_big > 0.0) || l_small <= 1e-20 * l_big) return FitStatus::kCollinear;
  return FitStatus::kOk;
}

// Whether `method` can resolve the ellipse of points normalised by `norm` in double precision.
bool PreciseEnough(const Normalisation& norm, FitMethod method) {
  const double largest = std::max(std::abs(norm.mx) + norm.sx, std::abs(norm.my) + norm.sy);
  const double spread = std::min(norm.sx, norm.sy);
  // The spacing of doubles at the largest coordinate against the spread: beyond a millionth,
  // the points' rounding is noise on the scale of the ellipse and no fitter can recover it.
  if (largest * std::numeric_limits<double>::epsilon() > kMinResolution * spread) return false;
  // B2AC and Halíř–Flusser solve on raw coordinates (as published): fourth powers of the
  // coordinates swamp the ellipse's own moments. Measured on exact 40 × 20 and 10 × 5
  // ellipses: errors of 1e-4 px at 500 × the spread from the origin, 0.02–5 px (with status
  // ok) beyond 1000 ×.
  if (method != FitMethod::kEdfe && largest > kMaxRawCoordinateRatio * spread) return false;
  return true;
}

// Moments Σ x^p y^q (p + q ≤ 4) of the (normalised, optionally perturbed) points, arranged
// into S. The 15 distinct moments cost ~20 flops per point.
struct Perturbation {
  std::uint64_t state{0};
  double sigma{0.0};
  // xorshift64* and Box–Muller: deterministic, allocation-free.
  double Uniform() {
    state ^= state >> 12;
    state ^= state << 25;
    state ^= state >> 27;
    const std::uint64_t v = state * 0x2545F4914F6CDD1Dull;
    return (static_cast<double>(v >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  }
  void Pair(double* a, double* b) {
    const double r = std::sqrt(-2.0 * std::log(Uniform()));
    const double phi = 2.0 * 3.14159265358979323846 * Uniform();
    *a = sigma * r * std::cos(phi);
    *b = sigma * r * std::sin(phi);
  }
};

Matrix6d Scatter(std::span<const Point2d> pts, const Normalisation& norm, Perturbation* noise) {
  double m40 = 0, m31 = 0, m22 = 0, m13 = 0, m04 = 0, m30 = 0, m21 = 0, m12 = 0, m03 = 0, m20 = 0,
         m11 = 0, m02 = 0, m10 = 0, m01 = 0;
  const double ix = 1.0 / norm.sx, iy = 1.0 / norm.sy;
  for (const Point2d& p : pts) {
    double x = (p.x - norm.mx) * ix, y = (p.y - norm.my) * iy;
    if (noise != nullptr) {
      double nx, ny;
      noise->Pair(&nx, &ny);
      x += nx, y += ny;
    }
    const double x2 = x * x, y2 = y * y, xy = x * y;
    m40 += x2 * x2, m31 += x2 * xy, m22 += x2 * y2, m13 += xy * y2, m04 += y2 * y2;
    m30 += x2 * x, m21 += x2 * y, m12 += x * y2, m03 += y2 * y;
    m20 += x2, m11 += xy, m02 += y2, m10 += x, m01 += y;
  }
  const double m00 = static_cast<double>(pts.size());
  Matrix6d s;
  // Monomials: x², xy, y², x, y, 1.
  s << m40, m31, m22, m30, m21, m20,  //
      m31, m22, m13, m21, m12, m11,   //
      m22, m13, m04, m12, m03, m02,   //
      m30, m21, m12, m20, m11, m10,   //
      m21, m12, m03, m11, m02, m01,   //
      m20, m11, m02, m10, m01, m00;
  return s;
}

// The conic in original coordinates from one in normalised coordinates, scaled to
// 4ac − b² = 1.
Conic Denormalise(const Vector6d& t, const Normalisation& n) {
  const double al = 1.0 / n.sx, be = -n.mx / n.sx, ga = 1.0 / n.sy, de = -n.my / n.sy;
  const double a = t(0), b = t(1), c = t(2), d = t(3), e = t(4), f = t(5);
  Conic out;
  out.k = {a * al * al,
           b * al * ga,
           c * ga * ga,
           2.0 * a * al * be + b * al * de + d * al,
           b * be * ga + 2.0 * c * ga * de + e * ga,
           a * be * be + b * be * de + c * de * de + d * be + e * de + f};
  const double disc = out.Discriminant();
  if (disc > 0.0) {
    const double scale = 1.0 / std::sqrt(disc);
    for (double& v : out.k) v *= scale;
  }
  return out;
}

// Of `conic` in coordinates centred on (mx, my).
double RmsSampson(std::span<const Point2d> pts, const Conic& conic, double mx, double my) {
  double sum = 0.0;
  for (const Point2d& p : pts) {
    const double d = conic.SampsonDistance(p.x - mx, p.y - my);
    sum += d * d;
  }
  return std::sqrt(sum / static_cast<double>(pts.size()));
}

// Sθ = λCθ for symmetric positive definite S, through S = VΛVᵀ: the eigenvector of the
// single positive eigenvalue of WᵀCW (W = VΛ^-½). Returns false when S is not numerically
// positive definite or no elliptic solution results.
bool SolveDefinite(const Eigen::SelfAdjointEigenSolver<Matrix6d>& es, Vector6d* theta) {
  const Vector6d& lambda = es.eigenvalues();
  if (!(lambda(0) > 0.0)) return false;
  const Matrix6d w = es.eigenvectors() * lambda.cwiseSqrt().cwiseInverse().asDiagonal();
  const Matrix6d k = w.transpose() * ConstraintMatrix() * w;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> ek(k);
  if (ek.info() != Eigen::Success || !(ek.eigenvalues()(5) > 0.0)) return false;
  Vector6d t = w * ek.eigenvectors().col(5);
  const double cv = ConstraintValue(t);
  if (!(cv > 0.0) || !t.allFinite()) return false;
  t /= std::sqrt(cv);
  if (t(0) + t(2) < 0.0) t = -t;
  *theta = t;
  return true;
}

FitResult FitEdfe(std::span<const Point2d> pts, const Normalisation& norm, const FitOptions& opt) {
  FitResult result;
  result.num_points = static_cast<int>(pts.size());
  const Matrix6d s = Scatter(pts, norm, nullptr);
  const Eigen::SelfAdjointEigenSolver<Matrix6d> es(s);
  if (es.info() != Eigen::Success) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  const Vector6d& lambda = es.eigenvalues();
  const double l_max = lambda(5);
  result.condition_number =
      lambda(0) > 0.0 ? l_max / lambda(0) : std::numeric_limits<double>::infinity();
  // A second (near-)zero eigenvalue: a pencil of conics passes through the points.
  if (lambda(1) <= 1e-14 * l_max) {
    result.status = FitStatus::kUnderdetermined;
    return result;
  }
  Vector6d theta;
  bool solved = false;
  if (lambda(0) >= opt.ill_conditioned_rcond * l_max) solved = SolveDefinite(es, &theta);
  if (!solved) {
    // Maini §3.2: perturb and average.
    result.perturbed = true;
    Perturbation noise{opt.perturbation_seed | 1u, opt.perturbation_sigma};
    Vector6d sum = Vector6d::Zero();
    int count = 0;
    for (int k = 0; k < std::max(1, opt.perturbation_replicates); ++k) {
      const Eigen::SelfAdjointEigenSolver<Matrix6d> ek(Scatter(pts, norm, &noise));
      Vector6d tk;
      if (ek.info() == Eigen::Success && SolveDefinite(ek, &tk)) {
        sum += tk;
        ++count;
      }
    }
    if (count == 0 || !(ConstraintValue(sum) > 0.0)) {
      result.status = FitStatus::kNoSolution;
      return result;
    }
    theta = sum / std::sqrt(ConstraintValue(sum));
  }
  result.conic = Denormalise(theta, norm);
  // The geometry comes from the conic in centred coordinates: in original ones, its constant
  // term cancels catastrophically far from the origin (a 40 × 20 ellipse at 1e10 came out
  // 362 × 181).
  const Normalisation scale_only{0.0, 0.0, norm.sx, norm.sy};
  const Conic centred = Denormalise(theta, scale_only);
  // The constrained fit always yields an ellipse; it is a wrong answer when the data lie on
  // another conic, which the unconstrained minimiser (S's null vector) reveals.
  const Vector6d free = es.eigenvectors().col(0);
  if (!(ConstraintValue(free) > 0.0)) {
    const Conic free_conic = Denormalise(free, scale_only);
    const double r_fit = RmsSampson(pts, centred, norm.mx, norm.my);
    const double r_free = RmsSampson(pts, free_conic, norm.mx, norm.my);
    const double floor = 1e-9 * std::max(norm.sx, norm.sy);
    if (r_fit > opt.non_elliptic_ratio * r_free + floor) {
      result.status = FitStatus::kNotAnEllipse;
      return result;
    }
  }
  if (ConicToEllipse(centred, &result.ellipse) != ConicKind::kEllipse) {
    result.status = FitStatus::kNotAnEllipse;
    return result;
  }
  result.ellipse.cx += norm.mx;
  result.ellipse.cy += norm.my;
  result.status = FitStatus::kOk;
  return result;
}

double ConditionNumber(const Matrix6d& s) {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> es(s, Eigen::EigenvaluesOnly);
  const Vector6d& l = es.eigenvalues();
  return l(0) > 0.0 ? l(5) / l(0) : std::numeric_limits<double>::infinity();
}

Conic ScaledConic(const Vector6d& t) {
  Conic c;
  const double cv = ConstraintValue(t);
  const double scale = cv > 0.0 ? 1.0 / std::sqrt(cv) : 1.0;
  for (int i = 0; i < 6; ++i) c.k[static_cast<std::size_t>(i)] = t(i) * scale;
  return c;
}

FitResult FitB2ac(std::span<const Point2d> pts, bool compute_condition) {
  FitResult result;
  result.num_points = static_cast<int>(pts.size());
  const Matrix6d s = Scatter(pts, Normalisation::Identity(), nullptr);
  // Raw coordinates (as published) overflow the scatter matrix for huge inputs, and Eigen's QZ
  // never returns on a non-finite matrix (found by fuzzing).
  if (!s.allFinite()) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  if (compute_condition) result.condition_number = ConditionNumber(s);
  const Eigen::GeneralizedEigenSolver<Matrix6d> ges(s, ConstraintMatrix(), true);
  if (ges.info() != Eigen::Success) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  // The published MATLAB keeps the eigenvalue with geval > 0 & ~isinf(geval).
  int best = -1;
  double best_lambda = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 6; ++i) {
    const std::complex<double> alpha = ges.alphas()(i);
    const double beta = ges.betas()(i);
    if (beta == 0.0 || std::abs(alpha.imag()) > 1e-12 * std::abs(alpha.real())) continue;
    const double lambda = alpha.real() / beta;
    if (!(lambda > 0.0) || !std::isfinite(lambda)) continue;
    if (lambda < best_lambda) best = i, best_lambda = lambda;
  }
  if (best < 0) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  const Vector6d t = ges.eigenvectors().col(best).real();
  if (!t.allFinite() || !(ConstraintValue(t) > 0.0)) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  result.conic = ScaledConic(t);
  result.status = ConicToEllipse(result.conic, &result.ellipse) == ConicKind::kEllipse
                      ? FitStatus::kOk
                      : FitStatus::kNoSolution;
  return result;
}

FitResult FitHalirFlusser(std::span<const Point2d> pts, bool compute_condition) {
  FitResult result;
  result.num_points = static_cast<int>(pts.size());
  const Matrix6d s = Scatter(pts, Normalisation::Identity(), nullptr);
  if (compute_condition) result.condition_number = ConditionNumber(s);
  const Eigen::Matrix3d s1 = s.topLeftCorner<3, 3>();
  const Eigen::Matrix3d s2 = s.topRightCorner<3, 3>();
  const Eigen::Matrix3d s3 = s.bottomRightCorner<3, 3>();
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(s3);
  if (!lu.isInvertible()) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  const Eigen::Matrix3d t = -lu.solve(s2.transpose());  // eq. 24
  const Eigen::Matrix3d m = s1 + s2 * t;                // reduced scatter matrix
  Eigen::Matrix3d mc;                                   // C₁⁻¹ M (eq. 29)
  mc.row(0) = m.row(2) / 2.0;
  mc.row(1) = -m.row(1);
  mc.row(2) = m.row(0) / 2.0;
  const Eigen::EigenSolver<Eigen::Matrix3d> es(mc, true);
  if (es.info() != Eigen::Success) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  int best = -1;
  double best_lambda = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3cd v = es.eigenvectors().col(i);
    if (v.imag().norm() > 1e-12 * v.real().norm()) continue;
    const Eigen::Vector3d a1 = v.real();
    if (!(4.0 * a1(0) * a1(2) - a1(1) * a1(1) > 0.0)) continue;
    const double lambda = std::abs(es.eigenvalues()(i).real());
    if (lambda < best_lambda) best = i, best_lambda = lambda;
  }
  if (best < 0) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  const Eigen::Vector3d a1 = es.eigenvectors().col(best).real();
  Vector6d theta;
  theta << a1, t * a1;
  if (!theta.allFinite()) {
    result.status = FitStatus::kNoSolution;
    return result;
  }
  result.conic = ScaledConic(theta);
  result.status = ConicToEllipse(result.conic, &result.ellipse) == ConicKind::kEllipse
                      ? FitStatus::kOk
                      : FitStatus::kNoSolution;
  return result;
}

// Σ of squared orthogonal distances.
// Foot points are found in blocks of this many (on the stack: no allocation).
constexpr std::size_t kFootBlock = 64;

double GeometricCost(std::span<const Point2d> pts, const Ellipse& el) {
  const EllipseFrame frame(el);
  double sum = 0.0;
  FootPoint feet[kFootBlock];
  for (std::size_t i = 0; i < pts.size(); i += kFootBlock) {
    const std::size_t n = std::min(kFootBlock, pts.size() - i);
    frame.ClosestPoints(pts.subspan(i, n), feet);
    for (std::size_t k = 0; k < n; ++k) sum += feet[k].distance * feet[k].distance;
  }
  return sum;
}

}  // namespace

double RmsDistance(std::span<const Point2d> pts, const Ellipse& el) {
  if (pts.empty()) return 0.0;
  return std::sqrt(GeometricCost(pts, el) / static_cast<double>(pts.size()));
}

namespace {

using Vector5d = Eigen::Matrix<double, 5, 1>;
using Matrix5d = Eigen::Matrix<double, 5, 5>;

// Cost Σ r², and the Gauss–Newton system JᵀJ, Jᵀr of the orthogonal distances r, in one pass.
// Two doubles (an SSE2 register) for the sums below.
using Pair = double __attribute__((vector_size(16)));

double EvaluateGeometric(std::span<const Point2d> pts, const Ellipse& el, Matrix5d* h,
                         Vector5d* g) {
  const EllipseFrame frame(el);
  const double c = frame.cos_angle(), s = frame.sin_angle();
  double cost = 0.0;
  // The lower triangle of Σ j jᵀ and Σ j r, two entries per register: each entry sums the
  // same products in the same order as Eigen's rankUpdate did (h(row, col) += j[col]·j[row]),
  // so the sums are the same to the last bit. Register k holds the entries in kLayout.
  Pair hs[9] = {}, gs[3] = {};
  FootPoint feet[kFootBlock];
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (i % kFootBlock == 0) {
      frame.ClosestPoints(pts.subspan(i, std::min(kFootBlock, pts.size() - i)), feet);
    }
    const FootPoint& fp = feet[i % kFootBlock];
    // d r / d q = −nᵀ ∂E/∂q at the foot point (the envelope theorem removes ∂t/∂q).
    const double j0 = -(c * fp.nx - s * fp.ny), j1 = -(s * fp.nx + c * fp.ny),
                 j2 = -fp.nx * fp.fx / el.a, j3 = -fp.ny * fp.fy / el.b,
                 j4 = fp.nx * fp.fy - fp.ny * fp.fx;
    const Pair p01{j0, j1}, p12{j1, j2}, p23{j2, j3}, p34{j3, j4}, p4{j4, 0.0};
    hs[0] += Pair{j0, j0} * p01;
    hs[1] += Pair{j0, j0} * p23;
    hs[2] += Pair{j0, j0} * p4;
    hs[3] += Pair{j1, j1} * p12;
    hs[4] += Pair{j1, j1} * p34;
    hs[5] += Pair{j2, j2} * p23;
    hs[6] += Pair{j2, j2} * p4;
    hs[7] += Pair{j3, j3} * p34;
    hs[8] += Pair{j4, j4} * p4;
    const Pair r{fp.distance, fp.distance};
    gs[0] += p01 * r;
    gs[1] += p23 * r;
    gs[2] += p4 * r;
    cost += fp.distance * fp.distance;
  }
  // (row, col) of each register's two entries; row 5 marks an unused lane.
  constexpr int kLayout[9][2][2] = {{{0, 0}, {1, 0}}, {{2, 0}, {3, 0}}, {{4, 0}, {5, 0}},
                                    {{1, 1}, {2, 1}}, {{3, 1}, {4, 1}}, {{2, 2}, {3, 2}},
                                    {{4, 2}, {5, 2}}, {{3, 3}, {4, 3}}, {{4, 4}, {5, 4}}};
  for (int k = 0; k < 9; ++k) {
    for (int lane = 0; lane < 2; ++lane) {
      const int row = kLayout[k][lane][0], col = kLayout[k][lane][1];
      if (row < 5) (*h)(row, col) = hs[k][lane];
    }
  }
  *g << gs[0][0], gs[0][1], gs[1][0], gs[1][1], gs[2][0];
  *h = h->selfadjointView<Eigen::Lower>();
  return cost;
}

}  // namespace

int RefineEllipseGeometric(std::span<const Point2d> pts, int max_iterations, Ellipse* start) {
  if (pts.size() < 5 || start == nullptr) return 0;
  Ellipse el = *start;
  Matrix5d h, h_next;
  Vector5d g, g_next;
  double cost = EvaluateGeometric(pts, el, &h, &g);
  if (!std::isfinite(cost)) return 0;
  double lambda = 1e-3;
  int accepted = 0;
  for (int it = 0; it < max_iterations; ++it) {
    const double scale = h.diagonal().maxCoeff();
    if (!(scale > 0.0) || !std::isfinite(scale)) break;
    bool improved = false, converged = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Matrix5d a = h;
      for (int i = 0; i < 5; ++i) a(i, i) += lambda * (h(i, i) + 1e-9 * scale);
      const Vector5d step = a.ldlt().solve(-g);
      Ellipse next = el;
      next.cx += step(0), next.cy += step(1), next.a += step(2), next.b += step(3),
          next.angle += step(4);
      if (!step.allFinite() || !(next.a > 0.0) || !(next.b > 0.0)) {
        lambda *= 10.0;
        continue;
      }
      const double next_cost = EvaluateGeometric(pts, next, &h_next, &g_next);
      if (next_cost < cost) {
        converged = cost - next_cost <= 1e-10 * cost ||
                    step.head<4>().cwiseAbs().maxCoeff() < 1e-9 * (1.0 + el.a);
        el = next, cost = next_cost, h = h_next, g = g_next;
        lambda = std::max(lambda * 0.1, 1e-12);
        improved = true;
        ++accepted;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved || converged) break;
  }
  if (accepted > 0) *start = Canonical(el);
  return accepted;
}

FitResult FitEllipse(std::span<const Point2d> points, const FitOptions& options) {
  FitResult result;
  result.num_points = static_cast<int>(points.size());
  Normalisation norm;
  result.status = CheckPoints(points, &norm);
  if (result.status != FitStatus::kOk) return result;
  if (!PreciseEnough(norm, options.method)) {
    result.status = FitStatus::kImprecise;
    return result;
  }
  switch (options.method) {
    case FitMethod::kEdfe:
      result = FitEdfe(points, norm, options);
      break;
    case FitMethod::kB2ac:
      result = FitB2ac(points, options.compute_condition);
      break;
    case FitMethod::kHalirFlusser:
      result = FitHalirFlusser(points, options.compute_condition);
      break;
  }
  if (!result.ok()) return result;
  if (options.refine) {
    result.refine_iterations =
        RefineEllipseGeometric(points, options.refine_max_iterations, &result.ellipse);
  }
  if (options.compute_rms) result.rms_distance = RmsDistance(points, result.ellipse);
  return result;
}

}  // namespace cubreach::vision
