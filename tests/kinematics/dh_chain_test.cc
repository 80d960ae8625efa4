#include "kinematics/dh_chain.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "kinematics/icub.h"

namespace cubreach::kinematics {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Isometry3d RotZ(double t) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(t, Eigen::Vector3d::UnitZ()));
}
Eigen::Isometry3d RotX(double t) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(t, Eigen::Vector3d::UnitX()));
}
Eigen::Isometry3d Trans(double x, double y, double z) {
  return Eigen::Isometry3d(Eigen::Translation3d(x, y, z));
}

std::vector<double> RandomWithinLimits(const DhChain& chain, std::mt19937_64* rng) {
  std::vector<double> q;
  for (const DhLink& l : chain.links()) {
    q.push_back(std::uniform_real_distribution<double>(l.min_position, l.max_position)(*rng));
  }
  return q;
}

TEST(DhChain, LinkTransformIsRzTzTxRx) {
  const DhLink link{"j", 0.12, -0.034, 0.7, -0.3, -1.0, 1.0};
  for (double q : {-0.9, 0.0, 0.45}) {
    const Eigen::Isometry3d expected =
        RotZ(q + link.offset) * Trans(0, 0, link.d) * Trans(link.a, 0, 0) * RotX(link.alpha);
    EXPECT_TRUE(DhChain::LinkTransform(link, q).isApprox(expected, 1e-14)) << q;
  }
}

TEST(DhChain, FramePosesComposeH0LinksHN) {
  const DhChain arm = MakeArm(Side::kRight);
  std::mt19937_64 rng(7);
  const std::vector<double> q = RandomWithinLimits(arm, &rng);
  Eigen::Isometry3d H = arm.H0();
  EXPECT_TRUE(arm.FramePose(q, -1).isApprox(H));
  for (int i = 0; i < arm.num_links(); ++i) {
    H = H * DhChain::LinkTransform(arm.link(i), q[static_cast<std::size_t>(i)]);
    EXPECT_TRUE(arm.FramePose(q, i).isApprox(H, 1e-12)) << i;
  }
  EXPECT_TRUE(arm.EndPose(q).isApprox(H * arm.HN(), 1e-12));
  std::vector<Eigen::Isometry3d> all(static_cast<std::size_t>(arm.num_links()) + 2);
  ASSERT_TRUE(arm.AllFramePoses(q, all));
  for (int i = -1; i <= arm.num_links(); ++i) {
    EXPECT_TRUE(all[static_cast<std::size_t>(i + 1)].isApprox(arm.FramePose(q, i), 1e-12)) << i;
  }
}

TEST(DhChain, BadSizesAndFramesAreRefused) {
  const DhChain arm = MakeArm(Side::kRight);
  const std::vector<double> short_q(9, 0.0);
  EXPECT_THROW(arm.EndPose(short_q), std::out_of_range);
  const std::vector<double> q(10, 0.0);
  EXPECT_THROW(arm.FramePose(q, 11), std::out_of_range);
  EXPECT_THROW(arm.FramePose(q, -2), std::out_of_range);
  std::vector<Eigen::Isometry3d> frames(5);
  EXPECT_FALSE(arm.AllFramePoses(q, frames));
  PositionJacobian J;
  EXPECT_FALSE(arm.PointJacobian(short_q, Eigen::Vector3d::Zero(), 10, &J));
  EXPECT_FALSE(arm.PointJacobian(q, Eigen::Vector3d::Zero(), -1, &J));
  std::vector<DhLink> too_many(kMaxLinks + 1, DhLink{"j", 0, 0, 0, 0, -1, 1});
  EXPECT_THROW(DhChain("x", Eigen::Isometry3d::Identity(), too_many), std::invalid_argument);
  EXPECT_THROW(DhChain("x", Eigen::Isometry3d::Identity(), {DhLink{"j", 0, 0, 0, 0, 1, -1}}),
               std::invalid_argument);
}

TEST(DhChain, PointJacobianMatchesFiniteDifferences) {
  const DhChain arm = MakeArm(Side::kRight);
  std::mt19937_64 rng(11);
  const Eigen::Vector3d p_frame(0.01, -0.02, 0.03);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<double> q = RandomWithinLimits(arm, &rng);
    for (int frame : {4, 7, arm.num_links()}) {
      PositionJacobian J;
      ASSERT_TRUE(arm.PointJacobian(q, p_frame, frame, &J));
      ASSERT_EQ(J.cols(), arm.num_links());
      const double h = 1e-6;
      for (int i = 0; i < arm.num_links(); ++i) {
        std::vector<double> qp = q, qm = q;
        qp[static_cast<std::size_t>(i)] += h;
        qm[static_cast<std::size_t>(i)] -= h;
        const Eigen::Vector3d fd =
            (arm.FramePose(qp, frame) * p_frame - arm.FramePose(qm, frame) * p_frame) / (2 * h);
        EXPECT_LT((J.col(i) - fd).norm(), 1e-8) << "frame " << frame << " joint " << i;
      }
    }
  }
}

TEST(DhChain, EndJacobianMatchesFiniteDifferences) {
  const DhChain eye = MakeEye(Side::kLeft);
  std::mt19937_64 rng(3);
  const std::vector<double> q = RandomWithinLimits(eye, &rng);
  GeometricJacobian J;
  ASSERT_TRUE(eye.EndJacobian(q, &J));
  const double h = 1e-6;
  for (int i = 0; i < eye.num_links(); ++i) {
    std::vector<double> qp = q, qm = q;
    qp[static_cast<std::size_t>(i)] += h;
    qm[static_cast<std::size_t>(i)] -= h;
    const Eigen::Isometry3d Hp = eye.EndPose(qp), Hm = eye.EndPose(qm);
    const Eigen::Vector3d v = (Hp.translation() - Hm.translation()) / (2 * h);
    // ω from dR/dq · Rᵀ = [ω]×.
    const Eigen::Matrix3d dR = (Hp.linear() - Hm.linear()) / (2 * h);
    const Eigen::Matrix3d W = dR * eye.EndPose(q).linear().transpose();
    const Eigen::Vector3d w(W(2, 1), W(0, 2), W(1, 0));
    EXPECT_LT((J.block<3, 1>(0, i) - v).norm(), 1e-8) << i;
    EXPECT_LT((J.block<3, 1>(3, i) - w).norm(), 1e-8) << i;
  }
}

TEST(DhChain, LimitsCheckAndClamp) {
  const DhChain torso = MakeTorso();
  std::vector<double> q{0.0, 0.0, 0.0};
  EXPECT_TRUE(torso.WithinLimits(q));
  q[0] = 90.0 * kPi / 180.0;  // pitch max is 84°
  EXPECT_FALSE(torso.WithinLimits(q));
  EXPECT_TRUE(torso.WithinLimits(q, 0.2));
  torso.ClampToLimits(q);
  EXPECT_DOUBLE_EQ(q[0], 84.0 * kPi / 180.0);
  EXPECT_TRUE(torso.WithinLimits(q));
}

}  // namespace
}  // namespace cubreach::kinematics
