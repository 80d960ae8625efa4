// The ellipse fitters: exactness, degenerate input, conditioning, the closest-point routine,
// and the accuracy protocol of the reference (random ellipses, arcs of 360°, 270°, 180° and
// 90°, noise 0–1 px) against OpenCV's fitEllipseDirect and fitEllipseAMS from the same run.

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "vision/ellipse/fit.h"

namespace cubreach::vision {
namespace {

constexpr double kPi = std::numbers::pi;

std::vector<Point2d> Sample(const Ellipse& e, int n, double arc_rad, double start_rad, double sigma,
                            std::mt19937* rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<Point2d> pts;
  const bool full = arc_rad >= 2.0 * kPi - 1e-9;
  for (int i = 0; i < n; ++i) {
    const double t = start_rad + (full ? arc_rad * i / n : arc_rad * i / (n - 1));
    Point2d p = e.PointAt(t);
    if (sigma > 0.0) {
      p.x += sigma * noise(*rng);
      p.y += sigma * noise(*rng);
    }
    pts.push_back(p);
  }
  return pts;
}

double CentreError(const Ellipse& a, const Ellipse& b) {
  return std::hypot(a.cx - b.cx, a.cy - b.cy);
}
double AxisError(const Ellipse& fit, const Ellipse& truth) {
  return std::max(std::abs(fit.a - truth.a), std::abs(fit.b - truth.b));
}

Ellipse FromRotatedRect(const cv::RotatedRect& r) {
  Ellipse e{r.center.x, r.center.y, r.size.width / 2.0, r.size.height / 2.0, r.angle * kPi / 180.0};
  return Canonical(e);
}

double AngleDiff(double a, double b) {
  double d = std::fmod(std::abs(a - b), kPi);
  return std::min(d, kPi - d);
}

TEST(EllipseFit, EveryMethodIsExactOnNoisyFreeDataWhereItHasASolution) {
  const Ellipse truth{160.3, 118.7, 42.0, 23.5, 0.6};
  std::mt19937 rng(1);
  const auto pts = Sample(truth, 60, 2 * kPi, 0.2, 0.0, &rng);
  for (FitMethod m : {FitMethod::kEdfe, FitMethod::kHalirFlusser}) {
    FitOptions o;
    o.method = m;
    const FitResult r = FitEllipse(pts, o);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << DescribeFailure(r);
    EXPECT_LT(CentreError(r.ellipse, truth), 1e-4) << ToString(m);
    EXPECT_LT(AxisError(r.ellipse, truth), 1e-4) << ToString(m);
    EXPECT_LT(AngleDiff(r.ellipse.angle, truth.angle), 1e-5) << ToString(m);
    EXPECT_LT(r.rms_distance, 1e-4) << ToString(m);
  }
}

TEST(EllipseFit, EdfeTakesThePerturbationPathOnlyForIllConditionedData) {
  const Ellipse truth{300.0, 200.0, 80.0, 50.0, 0.3};
  std::mt19937 rng(2);
  const FitResult exact = FitEllipse(Sample(truth, 100, 2 * kPi, 0.0, 0.0, &rng));
  ASSERT_TRUE(exact.ok());
  EXPECT_TRUE(exact.perturbed);  // points exactly on a conic: S is singular
  EXPECT_LT(CentreError(exact.ellipse, truth), 1e-3);
  const FitResult noisy = FitEllipse(Sample(truth, 100, 2 * kPi, 0.0, 0.3, &rng));
  ASSERT_TRUE(noisy.ok());
  EXPECT_FALSE(noisy.perturbed);
}

TEST(EllipseFit, FivePointsDetermineTheEllipse) {
  const Ellipse truth{50.0, 60.0, 30.0, 12.0, 1.1};
  std::vector<Point2d> pts;
  for (double t : {0.1, 1.3, 2.2, 3.9, 5.0}) pts.push_back(truth.PointAt(t));
  const FitResult r = FitEllipse(pts);
  ASSERT_TRUE(r.ok()) << DescribeFailure(r);
  EXPECT_LT(CentreError(r.ellipse, truth), 1e-3);
  EXPECT_LT(AxisError(r.ellipse, truth), 1e-3);
}

TEST(EllipseFit, DegenerateInputReturnsAReason) {
  std::vector<Point2d> four{{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  FitResult r = FitEllipse(four);
  EXPECT_EQ(r.status, FitStatus::kTooFewPoints);
  EXPECT_NE(DescribeFailure(r).find("4"), std::string::npos);

  std::vector<Point2d> line;
  for (int i = 0; i < 20; ++i) line.push_back({1.0 + 2.0 * i, 3.0 + 0.5 * i});
  for (FitMethod m : {FitMethod::kEdfe, FitMethod::kB2ac, FitMethod::kHalirFlusser}) {
    FitOptions o;
    o.method = m;
    EXPECT_EQ(FitEllipse(line, o).status, FitStatus::kCollinear) << ToString(m);
  }
  std::vector<Point2d> vertical(10, Point2d{5.0, 0.0});
  for (int i = 0; i < 10; ++i) vertical[static_cast<std::size_t>(i)].y = i;
  EXPECT_EQ(FitEllipse(vertical).status, FitStatus::kCollinear);
  EXPECT_EQ(FitEllipse(std::vector<Point2d>(8, Point2d{3.0, 4.0})).status, FitStatus::kCollinear);

  std::vector<Point2d> nan = line;
  nan[3].y = std::nan("");
  EXPECT_EQ(FitEllipse(nan).status, FitStatus::kNonFinite);
  nan[3].y = std::numeric_limits<double>::infinity();
  EXPECT_EQ(FitEllipse(nan).status, FitStatus::kNonFinite);

  // Points on a hyperbola xy = 100 and on a pair of crossing lines: no ellipse passes
  // through them.
  std::vector<Point2d> hyperbola;
  for (double x : {2.0, 4.0, 5.0, 10.0, 20.0, 25.0, 40.0, 50.0})
    hyperbola.push_back({x, 100.0 / x});
  r = FitEllipse(hyperbola);
  EXPECT_EQ(r.status, FitStatus::kNotAnEllipse) << ToString(r.status);
  std::vector<Point2d> cross;
  for (int i = -5; i <= 5; ++i) {
    if (i == 0) continue;
    cross.push_back({10.0 + i, 10.0 + i});
    cross.push_back({10.0 + i, 10.0 - i});
  }
  r = FitEllipse(cross);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(r.status == FitStatus::kNotAnEllipse || r.status == FitStatus::kUnderdetermined)
      << ToString(r.status);

  // Only four distinct points, repeated: a pencil of conics passes through them.
  std::vector<Point2d> repeated{{0, 0}, {4, 1}, {1, 5}, {-3, 2}, {0, 0}, {4, 1}, {1, 5}, {-3, 2}};
  EXPECT_EQ(FitEllipse(repeated).status, FitStatus::kUnderdetermined);
  for (FitStatus s : {FitStatus::kTooFewPoints, FitStatus::kCollinear, FitStatus::kNotAnEllipse,
                      FitStatus::kUnderdetermined, FitStatus::kNoSolution, FitStatus::kNonFinite}) {
    FitResult f;
    f.status = s;
    EXPECT_FALSE(DescribeFailure(f).empty());
  }
}

// Maini §4: B2AC as published fails on exact data where the scatter matrix is singular; EDFE
// never does. cond₂(S) of EDFE's normalised matrix is many orders of magnitude below B2AC's.
TEST(EllipseFit, B2acAsPublishedFailsOnExactDataWhereEdfeDoesNot) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int b2ac_failures = 0, edfe_failures = 0;
  double worst_edfe_cond = 0.0, best_b2ac_cond = std::numeric_limits<double>::infinity();
  const int trials = 100;
  for (int t = 0; t < trials; ++t) {
    Ellipse e;
    e.a = 20 + 130 * u(rng);
    e.b = e.a * (0.3 + 0.7 * u(rng));
    e.cx = 160 + 320 * u(rng);
    e.cy = 120 + 240 * u(rng);
    e.angle = kPi * u(rng);
    const auto pts = Sample(e, 50, 2 * kPi, 2 * kPi * u(rng), 0.0, &rng);
    FitOptions o;
    o.method = FitMethod::kB2ac;
    const FitResult b = FitEllipse(pts, o);
    const bool b_ok = b.ok() && CentreError(b.ellipse, e) < 0.1;
    b2ac_failures += b_ok ? 0 : 1;
    best_b2ac_cond = std::min(best_b2ac_cond, b.condition_number);
    const FitResult d = FitEllipse(pts);
    edfe_failures += (d.ok() && CentreError(d.ellipse, e) < 0.01) ? 0 : 1;
    // Maini's noisy-data figure: the normalised matrix of a noisy fit.
    const FitResult dn = FitEllipse(Sample(e, 50, 2 * kPi, 0.0, 0.5, &rng));
    worst_edfe_cond = std::max(worst_edfe_cond, dn.condition_number);
  }
  EXPECT_EQ(edfe_failures, 0);
  EXPECT_GT(b2ac_failures, trials / 10) << "B2AC (as published) is expected to fail on exact data";
  EXPECT_LT(worst_edfe_cond, 1e13);
  EXPECT_GT(best_b2ac_cond, 1e15);
}

TEST(EllipseFit, EdfeIsInvariantToTranslationAndLargeCoordinates) {
  const Ellipse truth{250.0, 250.0, 100.0, 50.0, kPi / 6};
  std::mt19937 rng(4);
  auto pts = Sample(truth, 100, kPi, 0.0, 0.5, &rng);
  const FitResult near = FitEllipse(pts);
  for (Point2d& p : pts) p.x += 1250.0, p.y += 850.0;  // centre (1500, 1100), §8.3
  const FitResult far = FitEllipse(pts);
  ASSERT_TRUE(near.ok() && far.ok());
  EXPECT_NEAR(far.ellipse.cx - 1250.0, near.ellipse.cx, 1e-6);
  EXPECT_NEAR(far.ellipse.cy - 850.0, near.ellipse.cy, 1e-6);
  EXPECT_NEAR(far.ellipse.a, near.ellipse.a, 1e-6);
  EXPECT_NEAR(far.ellipse.b, near.ellipse.b, 1e-6);
}

// Issue 16: a 40 × 20 ellipse at 1e10 came out 362 × 181 (the conic's constant term cancels
// in original coordinates); at 1e12 the points' rounding is a noticeable fraction of the
// ellipse and the fit is refused rather than made up. Every method is held to that.
TEST(EllipseFit, FarFromTheOriginEdfeStaysExactOrTheFitIsRefused) {
  for (double offset : {1e6, 1e8, 1e10}) {
    const Ellipse truth{offset, offset, 40.0, 20.0, 0.3};
    const FitResult r = FitEllipse(Sample(truth, 100, 2 * kPi, 0.0, 0.0, nullptr));
    ASSERT_TRUE(r.ok()) << offset << ": " << DescribeFailure(r);
    EXPECT_LT(CentreError(r.ellipse, truth), 1e-4) << offset;
    EXPECT_LT(AxisError(r.ellipse, truth), 1e-4) << offset;
    EXPECT_LT(AngleDiff(r.ellipse.angle, truth.angle), 1e-6) << offset;
  }
  for (double offset : {1e12, 1e14}) {
    const Ellipse truth{offset, offset, 40.0, 20.0, 0.3};
    const auto pts = Sample(truth, 100, 2 * kPi, 0.0, 0.0, nullptr);
    for (FitMethod m : {FitMethod::kEdfe, FitMethod::kB2ac, FitMethod::kHalirFlusser}) {
      FitOptions o;
      o.method = m;
      const FitResult r = FitEllipse(pts, o);
      EXPECT_EQ(r.status, FitStatus::kImprecise) << offset << " " << ToString(m);
      EXPECT_NE(DescribeFailure(r).find("too large"), std::string::npos);
    }
  }
  // B2AC and Halíř–Flusser solve on raw coordinates (as published): far out they fail or are
  // refused; they never return an ellipse that is not the one the points lie on (B2AC gave
  // 4 px errors at 1e6 with status ok).
  for (double a : {10.0, 40.0}) {
    for (double offset : {1e3, 5e3, 1e4, 3e4, 1e5, 1e6, 1e8, 1e10}) {
      const Ellipse truth{offset, offset, a, a / 2, 0.3};
      const auto pts = Sample(truth, 100, 2 * kPi, 0.0, 0.0, nullptr);
      for (FitMethod m : {FitMethod::kB2ac, FitMethod::kHalirFlusser}) {
        FitOptions o;
        o.method = m;
        const FitResult r = FitEllipse(pts, o);
        if (offset >= 1e5) {
          EXPECT_EQ(r.status, FitStatus::kImprecise) << offset;
        }
        if (!r.ok()) continue;
        EXPECT_LT(CentreError(r.ellipse, truth), 1e-3) << a << " " << offset << " " << ToString(m);
        EXPECT_LT(AxisError(r.ellipse, truth), 1e-3) << a << " " << offset << " " << ToString(m);
      }
    }
  }
}

// OpenCV #28627: near-circles with many points break Direct and AMS in 4.6 (a fixed det
// threshold on a matrix scaled by 1/n); EDFE has no such threshold.
TEST(EllipseFit, NearCirclesWithManyPointsStayExact) {
  std::mt19937 rng(5);
  for (int n : {50, 200, 1000, 3000}) {
    const Ellipse truth{320.0, 240.0, 60.0, 59.5, 0.2};
    const FitResult r = FitEllipse(Sample(truth, n, 2 * kPi, 0.0, 0.0, &rng));
    ASSERT_TRUE(r.ok()) << n;
    EXPECT_LT(CentreError(r.ellipse, truth), 1e-3) << n;
    EXPECT_LT(AxisError(r.ellipse, truth), 1e-3) << n;
  }
}

TEST(EllipseFit, GeometricRefinementLowersTheOrthogonalDistances) {
  std::mt19937 rng(6);
  const Ellipse truth{200.0, 150.0, 90.0, 40.0, 0.9};
  const auto pts = Sample(truth, 120, kPi / 2, 0.3, 0.5, &rng);
  FitOptions o;
  const FitResult algebraic = FitEllipse(pts, o);
  o.refine = true;
  const FitResult refined = FitEllipse(pts, o);
  ASSERT_TRUE(algebraic.ok() && refined.ok());
  EXPECT_GT(refined.refine_iterations, 0);
  EXPECT_LT(refined.rms_distance, algebraic.rms_distance);
  // Refining a perfect fit leaves it where it is.
  const auto clean = Sample(truth, 50, 2 * kPi, 0.0, 0.0, &rng);
  Ellipse start = truth;
  RefineEllipseGeometric(clean, 20, &start);
  EXPECT_LT(CentreError(start, truth), 1e-9);
}

// The batched foot points (SIMD lanes) are the scalar ones to the last bit, for points near
// and far, on the axes, at the centre, on circles and with the axes in either order, and for
// every batch length (the padded tail); in both builds of the batch.
TEST(EllipseGeometry, ClosestPointsAreClosestPointBitForBit) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Point2d> pts;
  for (const Ellipse& e :
       {Ellipse{10, -5, 30, 10, 0.4}, Ellipse{0, 0, 20, 19.99, 2.0}, Ellipse{3, 4, 5, 50, 1.0},
        Ellipse{7.5, 2.25, 12, 12, 0.0}, Ellipse{-3, 8, 4.5, 3.25, 3.0}}) {
    pts.clear();
    for (int k = 0; k < 300; ++k) {
      const double scale = k % 3 == 0 ? 80.0 : (k % 3 == 1 ? 1.2 * e.a : 0.05 * e.b);
      const Point2d q = e.PointAt(kPi * u(rng));
      pts.push_back(k % 2 == 0 ? Point2d{e.cx + scale * u(rng), e.cy + scale * u(rng)}
                               : Point2d{q.x + 0.3 * u(rng), q.y + 0.3 * u(rng)});
    }
    // The centre, points on both axes (inside and outside), and points on the ellipse.
    const double c = std::cos(e.angle), s = std::sin(e.angle);
    for (double t : {0.0, 0.5, 1.0, 1.5, -0.7}) {
      pts.push_back({e.cx + t * e.a * c, e.cy + t * e.a * s});
      pts.push_back({e.cx - t * e.b * s, e.cy + t * e.b * c});
    }
    for (int k = 0; k < 8; ++k) pts.push_back(e.PointAt(k * kPi / 4));
    const EllipseFrame frame(e);
    for (std::size_t n : {pts.size(), std::size_t{1}, std::size_t{2}, std::size_t{3},
                          std::size_t{5}, std::size_t{7}}) {
      std::vector<FootPoint> batch(n), baseline(n);
      frame.ClosestPoints(std::span<const Point2d>(pts.data(), n), batch.data());
      frame.ClosestPointsBaselineForTesting(std::span<const Point2d>(pts.data(), n),
                                            baseline.data());
      for (std::size_t k = 0; k < n; ++k) {
        // Both builds (AVX where the CPU has it, and SSE2).
        ASSERT_EQ(std::memcmp(&batch[k], &baseline[k], sizeof(FootPoint)), 0)
            << "ellipse a=" << e.a << " point " << k << " of " << n;
        const FootPoint one = frame.ClosestPoint(pts[k]);
        ASSERT_EQ(std::bit_cast<std::uint64_t>(batch[k].distance),
                  std::bit_cast<std::uint64_t>(one.distance))
            << "ellipse a=" << e.a << " point " << k << " of " << n;
        ASSERT_EQ(std::bit_cast<std::uint64_t>(batch[k].fx), std::bit_cast<std::uint64_t>(one.fx));
        ASSERT_EQ(std::bit_cast<std::uint64_t>(batch[k].fy), std::bit_cast<std::uint64_t>(one.fy));
        ASSERT_EQ(std::bit_cast<std::uint64_t>(batch[k].nx), std::bit_cast<std::uint64_t>(one.nx));
        ASSERT_EQ(std::bit_cast<std::uint64_t>(batch[k].ny), std::bit_cast<std::uint64_t>(one.ny));
      }
    }
  }
}

TEST(EllipseGeometry, ClosestPointMatchesDenseSampling) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const Ellipse& e :
       {Ellipse{10, -5, 30, 10, 0.4}, Ellipse{0, 0, 20, 19.99, 2.0}, Ellipse{3, 4, 5, 50, 1.0}}) {
    for (int k = 0; k < 200; ++k) {
      const Point2d p{e.cx + 80 * u(rng), e.cy + 80 * u(rng)};
      const FootPoint fp = ClosestPoint(e, p);
      // Dense sampling of the parametric angle, then a ternary search around the best sample.
      auto dist = [&](double t) {
        const Point2d q = e.PointAt(t);
        return std::hypot(q.x - p.x, q.y - p.y);
      };
      constexpr int kSamples = 4000;
      int best_i = 0;
      for (int i = 1; i < kSamples; ++i) {
        if (dist(2 * kPi * i / kSamples) < dist(2 * kPi * best_i / kSamples)) best_i = i;
      }
      double lo = 2 * kPi * (best_i - 1) / kSamples, hi = 2 * kPi * (best_i + 1) / kSamples;
      for (int it = 0; it < 100; ++it) {
        const double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
        if (dist(m1) < dist(m2)) {
          hi = m2;
        } else {
          lo = m1;
        }
      }
      const double best = dist(0.5 * (lo + hi));
      EXPECT_NEAR(std::abs(fp.distance), best, 1e-7) << "ellipse a=" << e.a << " point " << k;
      // The foot point is on the ellipse.
      EXPECT_NEAR(fp.fx * fp.fx / (e.a * e.a) + fp.fy * fp.fy / (e.b * e.b), 1.0, 1e-9);
      const Conic c = EllipseToConic(e);
      EXPECT_EQ(fp.distance < 0.0, c.Evaluate(p.x, p.y) < 0.0);
    }
  }
}

TEST(EllipseGeometry, ConicRoundTripAndKinds) {
  const Ellipse e{12.5, -3.0, 9.0, 4.0, 2.5};
  Ellipse back;
  ASSERT_EQ(ConicToEllipse(EllipseToConic(e), &back), ConicKind::kEllipse);
  EXPECT_NEAR(back.cx, e.cx, 1e-9);
  EXPECT_NEAR(back.cy, e.cy, 1e-9);
  EXPECT_NEAR(back.a, e.a, 1e-9);
  EXPECT_NEAR(back.b, e.b, 1e-9);
  EXPECT_NEAR(back.angle, e.angle, 1e-9);
  EXPECT_EQ(ConicToEllipse(Conic{{1, 0, -1, 0, 0, -1}}, &back), ConicKind::kHyperbola);
  EXPECT_EQ(ConicToEllipse(Conic{{1, 0, 0, 0, -1, 0}}, &back), ConicKind::kParabola);
  EXPECT_EQ(ConicToEllipse(Conic{{1, 0, 1, 0, 0, 1}}, &back), ConicKind::kImaginary);
  EXPECT_EQ(ConicToEllipse(Conic{{std::nan(""), 0, 1, 0, 0, 1}}, &back), ConicKind::kNotFinite);
}

// ---------------------------------------------------------------------------------------------
// The reference protocol. Random ellipses (centre anywhere in a 640 × 480 image, semi-major
// 20–150 px, axis ratio 0.3–1, any orientation), 100 points on an arc starting at a random
// parametric angle, Gaussian noise σ on x and y; 150 trials per cell from std::mt19937 seeded
// 12345. "No worse" means a median error at most 5 % (the Monte-Carlo resolution of 150
// trials) plus 0.002 px above OpenCV's in the same cell.

struct Cell {
  std::vector<double> centre, axis;
  int failures{0};
  void Add(bool ok, const Ellipse& fit, const Ellipse& truth) {
    if (!ok || !std::isfinite(fit.cx) || !std::isfinite(fit.a)) {
      ++failures;
      return;
    }
    centre.push_back(CentreError(fit, truth));
    axis.push_back(AxisError(fit, truth));
  }
  static double Median(std::vector<double> v) {
    if (v.empty()) return std::numeric_limits<double>::infinity();
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  }
  double centre_median() const { return Median(centre); }
  double axis_median() const { return Median(axis); }
};

TEST(EllipseProtocol, EdfeNeverFailsAndIsNoWorseThanOpenCvDirectAndAms) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double arcs_deg[] = {360.0, 270.0, 180.0, 90.0};
  const double sigmas[] = {0.0, 0.1, 0.25, 0.5, 1.0};
  constexpr int kTrials = 150;
  auto no_worse = [](double ours, double theirs) { return ours <= 1.05 * theirs + 0.002; };
  for (double arc : arcs_deg) {
    for (double sigma : sigmas) {
      Cell edfe, edfe_refined, direct, ams;
      for (int t = 0; t < kTrials; ++t) {
        Ellipse truth;
        truth.a = 20.0 + 130.0 * u(rng);
        truth.b = truth.a * (0.3 + 0.7 * u(rng));
        truth.cx = 160.0 + 320.0 * u(rng);
        truth.cy = 120.0 + 240.0 * u(rng);
        truth.angle = kPi * u(rng);
        const auto pts = Sample(truth, 100, arc * kPi / 180.0, 2 * kPi * u(rng), sigma, &rng);
        std::vector<cv::Point2f> cv_pts;
        for (const Point2d& p : pts)
          cv_pts.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
        FitOptions o;
        const FitResult a = FitEllipse(pts, o);
        edfe.Add(a.ok(), a.ellipse, truth);
        o.refine = true;
        const FitResult r = FitEllipse(pts, o);
        edfe_refined.Add(r.ok(), r.ellipse, truth);
        direct.Add(true, FromRotatedRect(cv::fitEllipseDirect(cv_pts)), truth);
        ams.Add(true, FromRotatedRect(cv::fitEllipseAMS(cv_pts)), truth);
      }
      const std::string cell = fmt::format(
          "arc {}°, σ {} px: EDFE {:.3f}/{:.3f}, EDFE+refine {:.3f}/{:.3f}, Direct {:.3f}/{:.3f}, "
          "AMS {:.3f}/{:.3f} (median centre/axis error, px)",
          arc, sigma, edfe.centre_median(), edfe.axis_median(), edfe_refined.centre_median(),
          edfe_refined.axis_median(), direct.centre_median(), direct.axis_median(),
          ams.centre_median(), ams.axis_median());
      SCOPED_TRACE(cell);
      EXPECT_EQ(edfe.failures, 0);
      EXPECT_EQ(edfe_refined.failures, 0);
      // The geometric refinement of EDFE, what detection uses, against both.
      EXPECT_TRUE(no_worse(edfe_refined.centre_median(), direct.centre_median()));
      EXPECT_TRUE(no_worse(edfe_refined.axis_median(), direct.axis_median()));
      EXPECT_TRUE(no_worse(edfe_refined.centre_median(), ams.centre_median()));
      EXPECT_TRUE(no_worse(edfe_refined.axis_median(), ams.axis_median()));
      // The algebraic EDFE minimises Fitzgibbon's criterion, as fitEllipseDirect does: it is
      // no worse than Direct (and exact on exact data, where Direct is not).
      EXPECT_TRUE(no_worse(edfe.centre_median(), direct.centre_median()));
      EXPECT_TRUE(no_worse(edfe.axis_median(), direct.axis_median()));
      if (sigma == 0.0) {
        EXPECT_LT(edfe.centre_median(), 0.002);
        EXPECT_LT(edfe.axis_median(), 0.002);
      }
    }
  }
}

}  // namespace
}  // namespace cubreach::vision
