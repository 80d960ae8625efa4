// Stereo triangulation against known points and cameras, its behaviour with image noise and
// degenerate input, and point lists.

#include <cmath>
#include <random>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/numeric_table.h"
#include "vision/point_list.h"
#include "vision/stereo.h"

namespace cubreach::vision {
namespace {

// The iCub's eyes: 68 mm apart, verging on a point 0.5 m ahead. World frame here: the left
// camera's optical centre at x = −34 mm, both looking along +z.
struct Rig {
  hal::CameraIntrinsics k;
  Eigen::Isometry3d X_WorldLeft = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_WorldRight = Eigen::Isometry3d::Identity();
  explicit Rig(bool distorted) {
    k.width = 320, k.height = 240, k.fx = 257.34, k.fy = 257.34, k.cx = 160.0, k.cy = 120.0;
    if (distorted) k.distortion = {-0.12, 0.05, 0.001, -0.0005, -0.01};
    const double vergence = std::atan2(0.034, 0.5);
    X_WorldLeft.translation() = Eigen::Vector3d(-0.034, 0.0, 0.0);
    X_WorldLeft.linear() = Eigen::AngleAxisd(vergence, Eigen::Vector3d::UnitY()).toRotationMatrix();
    X_WorldRight.translation() = Eigen::Vector3d(0.034, 0.0, 0.0);
    X_WorldRight.linear() = Eigen::AngleAxisd(-vergence, Eigen::Vector3d::UnitY()).toRotationMatrix();
  }
  bool Image(const Eigen::Vector3d& p_World, Eigen::Vector2d* l, Eigen::Vector2d* r) const {
    return ProjectPoint(k, X_WorldLeft.inverse() * p_World, l) &&
           ProjectPoint(k, X_WorldRight.inverse() * p_World, r);
  }
};

TEST(Stereo, ProjectAndUndistortAreInverse) {
  const Rig rig(true);
  for (double x : {-0.5, -0.1, 0.0, 0.2, 0.45}) {
    for (double y : {-0.35, 0.0, 0.3}) {
      Eigen::Vector2d uv, xy;
      ASSERT_TRUE(ProjectPoint(rig.k, Eigen::Vector3d(x, y, 1.0), &uv));
      ASSERT_TRUE(Undistort(rig.k, uv, &xy));
      EXPECT_NEAR(xy.x(), x, 1e-9);
      EXPECT_NEAR(xy.y(), y, 1e-9);
    }
  }
  Eigen::Vector2d uv;
  EXPECT_FALSE(ProjectPoint(rig.k, Eigen::Vector3d(0.0, 0.0, -1.0), &uv));
  Eigen::Vector2d xy;
  EXPECT_FALSE(Undistort(rig.k, Eigen::Vector2d(std::nan(""), 0.0), &xy));
}

TEST(Stereo, KnownPointsAtHalfAMetreToBetterThanAMillimetre) {
  for (bool distorted : {false, true}) {
    const Rig rig(distorted);
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    double worst = 0.0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d p(0.12 * u(rng), 0.09 * u(rng), 0.5 + 0.05 * u(rng));
      Eigen::Vector2d l, r;
      ASSERT_TRUE(rig.Image(p, &l, &r));
      const Triangulation t = Triangulate(rig.k, rig.X_WorldLeft, l, rig.k, rig.X_WorldRight, r);
      ASSERT_TRUE(t.ok()) << ToString(t.status);
      worst = std::max(worst, (t.p_World - p).norm());
      EXPECT_LT(t.reprojection_error_px, 1e-6);
      EXPECT_GT(t.ray_angle_rad, 0.1);
    }
    EXPECT_LT(worst, 1e-3) << (distorted ? "distorted" : "pinhole");
    EXPECT_LT(worst, 1e-8) << "noise-free triangulation should be exact";
  }
}

// With Gaussian noise on the image points, the error grows in proportion to the noise, as
// first-order error propagation predicts (depth error ≈ z²/(f·b)·σ_disparity), and the
// reprojection error reports the noise.
TEST(Stereo, DegradesGracefullyWithImageNoise) {
  const Rig rig(true);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  double previous = 0.0;
  for (double sigma : {0.1, 0.25, 0.5, 1.0, 2.0}) {
    double sum2 = 0.0, reproj2 = 0.0;
    const int n = 400;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p(0.1 * u(rng), 0.08 * u(rng), 0.5);
      Eigen::Vector2d l, r;
      ASSERT_TRUE(rig.Image(p, &l, &r));
      l += sigma * Eigen::Vector2d(noise(rng), noise(rng));
      r += sigma * Eigen::Vector2d(noise(rng), noise(rng));
      const Triangulation t = Triangulate(rig.k, rig.X_WorldLeft, l, rig.k, rig.X_WorldRight, r);
      ASSERT_TRUE(t.ok());
      sum2 += (t.p_World - p).squaredNorm();
      reproj2 += t.reprojection_error_px * t.reprojection_error_px;
    }
    const double rms = std::sqrt(sum2 / n), reproj = std::sqrt(reproj2 / n);
    // Depth dominates: z²/(f·b) · √2·σ (disparity noise of two points).
    const double predicted = 0.5 * 0.5 / (rig.k.fx * 0.068) * std::sqrt(2.0) * sigma;
    SCOPED_TRACE(fmt::format("σ {} px: RMS error {:.2f} mm (first order {:.2f} mm), "
                             "reprojection {:.3f} px",
                             sigma, 1e3 * rms, 1e3 * predicted, reproj));
    EXPECT_GT(rms, previous);
    EXPECT_LT(rms, 1.5 * predicted);
    EXPECT_GT(rms, 0.6 * predicted);
    // One redundant coordinate of four: the residual is about σ/√2 per image.
    EXPECT_GT(reproj, 0.3 * sigma);
    EXPECT_LT(reproj, 1.0 * sigma);
    previous = rms;
  }
}

TEST(Stereo, DegenerateInputReturnsAReason) {
  const Rig rig(false);
  // Both cameras looking the same way from the same place: parallel rays.
  const Triangulation same = Triangulate(rig.k, rig.X_WorldLeft, {160, 120}, rig.k,
                                         rig.X_WorldLeft, {160, 120});
  EXPECT_EQ(same.status, TriangulationStatus::kParallelRays);
  // Rays that meet behind the cameras.
  Eigen::Isometry3d right = Eigen::Isometry3d::Identity();
  right.translation() = Eigen::Vector3d(0.068, 0.0, 0.0);
  const Triangulation behind = Triangulate(rig.k, Eigen::Isometry3d::Identity(), {100, 120},
                                           rig.k, right, {220, 120});
  EXPECT_EQ(behind.status, TriangulationStatus::kBehindCamera);
  EXPECT_EQ(Triangulate(rig.k, rig.X_WorldLeft, {std::nan(""), 1.0}, rig.k, rig.X_WorldRight,
                        {1.0, 1.0})
                .status,
            TriangulationStatus::kNonFinite);
  for (auto s : {TriangulationStatus::kOk, TriangulationStatus::kNonFinite,
                 TriangulationStatus::kParallelRays, TriangulationStatus::kBehindCamera}) {
    EXPECT_STRNE(ToString(s), "?");
  }
}

// ---------------------------------------------------------------------------------------------

TEST(PointList, ParsesPointsAndLocatesMalformedLines) {
  std::istringstream good("# a comment\n1 2\n\n3.5,4e1\n  -5\t6 \n");
  const auto pts = ParsePointList(good, "<stdin>");
  ASSERT_EQ(pts.size(), 3u);
  EXPECT_EQ(pts[1].y, 40.0);
  EXPECT_EQ(pts[2].x, -5.0);
  auto error = [](const std::string& text) {
    std::istringstream in(text);
    try {
      ParsePointList(in, "<stdin>");
    } catch (const files::TableError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error("1 2\n3 x4\n").rfind("<stdin>:2:3:", 0), 0u) << error("1 2\n3 x4\n");
  EXPECT_NE(error("1 2 3\n").find("<stdin>:1:"), std::string::npos);
  EXPECT_NE(error("1\n").find("<stdin>:1:"), std::string::npos);
  EXPECT_NE(error("1 nan\n").find("finite"), std::string::npos);
  std::istringstream empty("\n# nothing\n");
  EXPECT_TRUE(ParsePointList(empty, "<stdin>").empty());
}

}  // namespace
}  // namespace cubreach::vision
