#include "kinematics/camera.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "kinematics/frames.h"
#include "kinematics/icub.h"

namespace cubreach::kinematics {
namespace {

TEST(Camera, ProjectsWithTheIntrinsics) {
  const hal::CameraIntrinsics k;  // 320×240, f 257.34, c (160, 120)
  Eigen::Vector2d uv;
  ASSERT_TRUE(Project(k, Eigen::Vector3d(0.1, -0.05, 0.5), &uv));
  EXPECT_NEAR(uv.x(), 160.0 + 257.34 * 0.2, 1e-12);
  EXPECT_NEAR(uv.y(), 120.0 - 257.34 * 0.1, 1e-12);
  uv << -7, -7;
  EXPECT_FALSE(Project(k, Eigen::Vector3d(0.1, 0.0, -0.5), &uv));
  EXPECT_FALSE(Project(k, Eigen::Vector3d(0.1, 0.0, 0.0), &uv));
  EXPECT_EQ(uv, Eigen::Vector2d(-7, -7));
  EXPECT_TRUE(InImage(k, Eigen::Vector2d(-0.5, 239.4)));
  EXPECT_FALSE(InImage(k, Eigen::Vector2d(319.5, 10)));
  EXPECT_FALSE(InImage(k, Eigen::Vector2d(10, -0.6)));
}

TEST(Camera, ProjectionJacobianMatchesFiniteDifferences) {
  const hal::CameraIntrinsics k;
  const Eigen::Vector3d p(0.07, 0.03, 0.4);
  const Eigen::Matrix<double, 2, 3> J = ProjectionJacobian(k, p);
  const double h = 1e-7;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    dp(i) = h;
    Eigen::Vector2d a, b;
    Project(k, p + dp, &a);
    Project(k, p - dp, &b);
    EXPECT_LT((J.col(i) - (a - b) / (2 * h)).norm(), 1e-5) << i;
  }
}

TEST(Camera, ArmImageJacobianMatchesFiniteDifferences) {
  const IcubKinematics kin;
  const TorsoAngles torso{};
  const HeadAngles head{-0.6, 0.0, 0.0, -0.3, 0.0, 0.1};
  const Eigen::Isometry3d X_CameraRoot = kin.X_RootCamera(Side::kLeft, torso, head).inverse();
  const DhChain& arm = kin.arm(Side::kRight);
  std::vector<double> q{0, 0, 0, -0.6, 0.4, 0.3, 1.2, 0.0, -0.3, 0.0};
  const Eigen::Vector3d marker(0.01, 0.02, 0.015);
  const hal::CameraIntrinsics k;
  Eigen::Vector2d uv;
  ImageJacobian J;
  ASSERT_TRUE(ChainPointImageJacobian(arm, q, marker, arm.num_links(), X_CameraRoot, k, &uv, &J));
  Eigen::Vector2d expected;
  ASSERT_TRUE(Project(k, X_CameraRoot * (arm.EndPose(q) * marker), &expected));
  EXPECT_LT((uv - expected).norm(), 1e-9);
  const double h = 1e-6;
  for (int i = 0; i < arm.num_links(); ++i) {
    std::vector<double> qp = q, qm = q;
    qp[static_cast<std::size_t>(i)] += h;
    qm[static_cast<std::size_t>(i)] -= h;
    Eigen::Vector2d a, b;
    Project(k, X_CameraRoot * (arm.EndPose(qp) * marker), &a);
    Project(k, X_CameraRoot * (arm.EndPose(qm) * marker), &b);
    EXPECT_LT((J.col(i) - (a - b) / (2 * h)).norm(), 1e-5) << i;
  }
  // A point behind the camera has no image Jacobian.
  const Eigen::Isometry3d flipped =
      Eigen::Isometry3d(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY())) *
      X_CameraRoot;
  EXPECT_FALSE(ChainPointImageJacobian(arm, q, marker, arm.num_links(), flipped, k, &uv, &J));
}

TEST(Camera, SphereOnAxisIsACircle) {
  const hal::CameraIntrinsics k;
  ImageEllipse e;
  const double d = 0.5, r = 0.04;
  ASSERT_TRUE(ProjectSphere(k, Eigen::Vector3d(0, 0, d), r, &e));
  EXPECT_NEAR(e.centre.x(), 160.0, 1e-9);
  EXPECT_NEAR(e.centre.y(), 120.0, 1e-9);
  const double expected = 257.34 * r / std::sqrt(d * d - r * r);
  EXPECT_NEAR(e.semi_major, expected, 1e-9);
  EXPECT_NEAR(e.semi_minor, expected, 1e-9);
  EXPECT_FALSE(ProjectSphere(k, Eigen::Vector3d(0, 0, 0.03), r, &e));  // the camera is inside
  EXPECT_FALSE(ProjectSphere(k, Eigen::Vector3d(0, 0, 0.5), 0.0, &e));
}

// Off axis the outline is an ellipse whose centre is not the centre's projection; check it
// against the silhouette itself, sampled by casting rays through a fine grid of image points.
TEST(Camera, SphereOffAxisMatchesItsSampledSilhouette) {
  const hal::CameraIntrinsics k;
  const Eigen::Vector3d c(0.2, -0.12, 0.45);
  const double r = 0.05;
  ImageEllipse e;
  ASSERT_TRUE(ProjectSphere(k, c, r, &e));
  Eigen::Vector2d centre_projection;
  Project(k, c, &centre_projection);
  EXPECT_GT((e.centre - centre_projection).norm(), 1.0);  // perspective shifts it outwards

  const double step = 0.05;  // px
  double sum_u = 0, sum_v = 0, count = 0;
  for (double v = e.centre.y() - 60; v < e.centre.y() + 60; v += step) {
    for (double u = e.centre.x() - 60; u < e.centre.x() + 60; u += step) {
      const Eigen::Vector3d d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const double t = d.dot(c) / d.squaredNorm();
      if ((t * d - c).squaredNorm() <= r * r) {
        sum_u += u;
        sum_v += v;
        count += 1;
      }
    }
  }
  ASSERT_GT(count, 1000);
  EXPECT_NEAR(sum_u / count, e.centre.x(), 0.01);
  EXPECT_NEAR(sum_v / count, e.centre.y(), 0.01);
  EXPECT_NEAR(count * step * step, std::numbers::pi * e.semi_major * e.semi_minor,
              0.002 * count * step * step);
  // The major axis points away from the principal point (radial elongation).
  const Eigen::Vector2d radial = (e.centre - Eigen::Vector2d(k.cx, k.cy)).normalized();
  const Eigen::Vector2d axis(std::cos(e.angle), std::sin(e.angle));
  EXPECT_GT(std::abs(radial.dot(axis)), 0.999);
  EXPECT_GT(e.semi_major, e.semi_minor);
}

}  // namespace
}  // namespace cubreach::kinematics
