#include "kinematics/icub.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "kinematics/frames.h"

namespace cubreach::kinematics {
namespace {

constexpr double kPi = std::numbers::pi;
double Deg(double d) {
  return d * kPi / 180.0;
}

std::vector<double> RandomWithinLimits(const DhChain& chain, std::mt19937_64* rng) {
  std::vector<double> q;
  for (const DhLink& l : chain.links()) {
    q.push_back(std::uniform_real_distribution<double>(l.min_position, l.max_position)(*rng));
  }
  return q;
}

TEST(HardwareVersion, Parses) {
  EXPECT_EQ(ParseHardwareVersion("2"), (HardwareVersion{2, 0}));
  EXPECT_EQ(ParseHardwareVersion("v1.7"), (HardwareVersion{1, 7}));
  EXPECT_EQ(ParseHardwareVersion("2.10"), (HardwareVersion{2, 10}));
  EXPECT_NE(ParseHardwareVersion("2.10"), ParseHardwareVersion("2.1"));
  for (const char* bad : {"", "v", "two", "2.", "2.x", "-1", "1.7.2", "2 "}) {
    EXPECT_THROW(ParseHardwareVersion(bad), std::invalid_argument) << bad;
  }
  EXPECT_THROW(MakeArm(Side::kRight, {3, 0}), std::invalid_argument);
  EXPECT_THROW(MakeEye(Side::kLeft, {0, 5}), std::invalid_argument);
}

// Spot checks against the iKin tables (the reference's §3–§5), one per version-dependent value.
TEST(IcubChains, TablesMatchIkin) {
  const DhChain r2 = MakeArm(Side::kRight, {2, 0});
  ASSERT_EQ(r2.num_links(), 10);
  EXPECT_DOUBLE_EQ(r2.link(2).a, -0.0233647);
  EXPECT_DOUBLE_EQ(r2.link(2).offset, Deg(-105.0));
  EXPECT_DOUBLE_EQ(r2.link(5).d, -0.15228);
  EXPECT_DOUBLE_EQ(r2.link(7).d, -0.1413);
  EXPECT_DOUBLE_EQ(r2.link(9).d, 0.02598);
  EXPECT_DOUBLE_EQ(r2.link(9).offset, kPi);
  EXPECT_DOUBLE_EQ(r2.link(4).max_position, Deg(160.8));
  EXPECT_DOUBLE_EQ(r2.link(6).min_position, Deg(5.5));
  EXPECT_DOUBLE_EQ(MakeArm(Side::kRight, {1, 0}).link(7).d, -0.1373);
  EXPECT_DOUBLE_EQ(MakeArm(Side::kRight, {1, 7}).link(7).d, -0.1413);
  EXPECT_DOUBLE_EQ(MakeArm(Side::kRight, {1, 7}).link(9).d, 0.016);
  const DhChain l2 = MakeArm(Side::kLeft);
  EXPECT_DOUBLE_EQ(l2.link(5).offset, Deg(75.0));
  EXPECT_DOUBLE_EQ(l2.link(9).d, -0.02598);
  EXPECT_DOUBLE_EQ(l2.link(9).offset, 0.0);
  EXPECT_TRUE(r2.H0().matrix().isApprox(
      (Eigen::Matrix4d() << 0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0, 0, 0, 0, 1).finished()));

  const DhChain e2 = MakeEye(Side::kLeft);
  ASSERT_EQ(e2.num_links(), 8);
  EXPECT_DOUBLE_EQ(e2.link(2).d, -0.2233);
  EXPECT_DOUBLE_EQ(e2.link(3).a, 0.0095);
  EXPECT_DOUBLE_EQ(e2.link(5).a, -0.0509);
  EXPECT_DOUBLE_EQ(e2.link(5).d, 0.08205);
  EXPECT_DOUBLE_EQ(e2.link(6).d, -0.034);
  EXPECT_DOUBLE_EQ(MakeEye(Side::kRight).link(6).d, 0.034);
  EXPECT_DOUBLE_EQ(MakeHeadCenter().link(6).d, 0.0);
  const DhChain e1 = MakeEye(Side::kRight, {1, 0});
  EXPECT_DOUBLE_EQ(e1.link(3).a, 0.033);
  EXPECT_DOUBLE_EQ(e1.link(4).d, 0.001);
  EXPECT_DOUBLE_EQ(e1.link(5).d, 0.0825);
  EXPECT_DOUBLE_EQ(MakeEye(Side::kRight, {2, 10}).HN().translation().z(), -9.83e-3);
  EXPECT_DOUBLE_EQ(MakeEye(Side::kRight, {2, 10}).link(2).a, 0.0053);
  EXPECT_DOUBLE_EQ(MakeEye(Side::kRight, {2, 8}).HN().translation().z(), -0.01);
  EXPECT_DOUBLE_EQ(MakeTorso().link(2).d, -0.1933);
}

// The left arm's table is the right arm's mirrored in the sagittal plane (y → −y), with torso
// roll and yaw mirrored too: an independent check of both transcriptions.
TEST(IcubChains, ArmsAreMirrorImages) {
  const DhChain right = MakeArm(Side::kRight), left = MakeArm(Side::kLeft);
  std::mt19937_64 rng(5);
  const Eigen::Matrix3d M = Eigen::Vector3d(1, -1, 1).asDiagonal();
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> q = RandomWithinLimits(right, &rng);
    std::vector<double> q_left = q;
    q_left[1] = -q[1];
    q_left[2] = -q[2];
    for (int frame = 3; frame <= right.num_links(); ++frame) {
      const Eigen::Vector3d pr = right.FramePose(q, frame).translation();
      const Eigen::Vector3d pl = left.FramePose(q_left, frame).translation();
      EXPECT_LT((M * pr - pl).norm(), 1e-12) << "frame " << frame;
    }
  }
}

TEST(IcubChains, EyesDifferByTheBaselineAlongTheTiltAxis) {
  const DhChain left = MakeEye(Side::kLeft), right = MakeEye(Side::kRight);
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<double> q = RandomWithinLimits(left, &rng);
    const Eigen::Isometry3d tilt_base = left.FramePose(q, 5);
    const Eigen::Vector3d d = left.EndPose(q).translation() - right.EndPose(q).translation();
    EXPECT_NEAR(d.norm(), 0.068, 1e-12);
    EXPECT_LT((d - (-0.068) * tilt_base.linear().col(2)).norm(), 1e-12);
  }
}

TEST(IcubChains, EyeFrameIsTheOpenCvCameraFrame) {
  const IcubKinematics kin;
  const TorsoAngles torso{};
  HeadAngles head{};
  for (Side side : {Side::kLeft, Side::kRight}) {
    const Eigen::Isometry3d X = kin.X_WorldCamera(side, torso, head);
    // At the zero pose the optical axis looks forward, image x to the right, image y down.
    EXPECT_LT((X.linear().col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
    EXPECT_LT((X.linear().col(0) + Eigen::Vector3d::UnitY()).norm(), 1e-12);
    EXPECT_LT((X.linear().col(1) + Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    EXPECT_NEAR(X.translation().y(), side == Side::kLeft ? 0.034 : -0.034, 1e-12);
    EXPECT_GT(X.translation().z(), 0.9);  // head height: root 0.5976 m + ~0.35 m
  }
  // Positive neck pitch and tilt look up, positive neck yaw looks left, positive version right.
  // A vector, not an expression into the temporary pose.
  auto axis = [&](HeadAngles h) -> Eigen::Vector3d {
    return kin.X_WorldCamera(Side::kLeft, torso, h).linear().col(2);
  };
  head = {0.3, 0, 0, 0, 0, 0};
  EXPECT_GT(axis(head).z(), 0.25);
  head = {0, 0, 0, 0.3, 0, 0};
  EXPECT_GT(axis(head).z(), 0.25);
  head = {0, 0, 0.3, 0, 0, 0};
  EXPECT_GT(axis(head).y(), 0.25);
  head = {0, 0, 0, 0, 0.3, 0};
  EXPECT_LT(axis(head).y(), -0.25);
}

TEST(IcubChains, PositiveVergenceConverges) {
  const IcubKinematics kin;
  const TorsoAngles torso{};
  const HeadAngles head{0, 0, 0, 0, 0.0, Deg(10.0)};
  const Eigen::Isometry3d L = kin.X_WorldCamera(Side::kLeft, torso, head);
  const Eigen::Isometry3d R = kin.X_WorldCamera(Side::kRight, torso, head);
  // Left eye (at +y) looks towards −y, the right eye towards +y: the axes cross ahead.
  EXPECT_LT(L.linear().col(2).y(), 0.0);
  EXPECT_GT(R.linear().col(2).y(), 0.0);
  // Where the optical axes meet: b/2 / tan(vergence/2) ahead of the eyes.
  const double t = 0.034 / std::tan(Deg(5.0));
  const Eigen::Vector3d fix_l = L.translation() + L.linear().col(2) * (t / std::cos(Deg(5.0)));
  const Eigen::Vector3d fix_r = R.translation() + R.linear().col(2) * (t / std::cos(Deg(5.0)));
  EXPECT_LT((fix_l - fix_r).norm(), 1e-9);
}

TEST(BoardOrder, ArmTorsoAndHeadMappings) {
  const TorsoAngles torso{0.1, 0.2, 0.3};  // yaw, roll, pitch
  const ArmAngles arm{1, 2, 3, 4, 5, 6, 7};
  std::array<double, kArmChainLinks> chain{};
  ArmChainAngles(torso, arm, chain);
  EXPECT_EQ(chain, (std::array<double, 10>{0.3, 0.2, 0.1, 1, 2, 3, 4, 5, 6, 7}));
  TorsoAngles torso_back{};
  ArmAngles arm_back{};
  ArmBoardAngles(chain, torso_back, arm_back);
  EXPECT_EQ(torso_back, torso);
  EXPECT_EQ(arm_back, arm);
  std::array<double, 3> torso_chain{};
  TorsoChainAngles(torso, torso_chain);
  EXPECT_EQ(torso_chain, (std::array<double, 3>{0.3, 0.2, 0.1}));

  const HeadAngles head{0.01, 0.02, 0.03, 0.04, 0.2, 0.1};
  std::array<double, kEyeChainLinks> left{}, right{};
  EyeChainAngles(Side::kLeft, torso, head, left);
  EyeChainAngles(Side::kRight, torso, head, right);
  EXPECT_EQ(left, (std::array<double, 8>{0.3, 0.2, 0.1, 0.01, 0.02, 0.03, 0.04, 0.25}));
  EXPECT_DOUBLE_EQ(right[7], 0.15);
  const auto vv = VersionVergence(left[7], right[7]);
  EXPECT_DOUBLE_EQ(vv[0], 0.2);
  EXPECT_DOUBLE_EQ(vv[1], 0.1);
}

TEST(BoardOrder, BoardJointLimits) {
  const auto arm = ArmBoardJoints(Side::kRight);
  ASSERT_EQ(arm.size(), 7u);
  EXPECT_EQ(arm[0].name, "r_shoulder_pitch");
  EXPECT_DOUBLE_EQ(arm[0].min_position, Deg(-95.5));
  EXPECT_EQ(arm[3].name, "r_elbow");
  EXPECT_DOUBLE_EQ(arm[3].max_position, Deg(106.0));
  const auto torso = TorsoBoardJoints();
  ASSERT_EQ(torso.size(), 3u);
  EXPECT_EQ(torso[0].name, "torso_yaw");
  EXPECT_EQ(torso[2].name, "torso_pitch");
  EXPECT_DOUBLE_EQ(torso[2].max_position, Deg(84.0));
  const auto head = HeadBoardJoints();
  ASSERT_EQ(head.size(), 6u);
  EXPECT_EQ(head[0].name, "neck_pitch");
  EXPECT_DOUBLE_EQ(head[0].min_position, Deg(-40.0));
  EXPECT_DOUBLE_EQ(head[3].max_position, Deg(15.0));
  // Every version/vergence in the box keeps each eye pan within its link limits.
  const DhChain eye = MakeEye(Side::kLeft);
  for (double version : {head[4].min_position, head[4].max_position}) {
    for (double vergence : {head[5].min_position, head[5].max_position}) {
      for (Side side : {Side::kLeft, Side::kRight}) {
        const double pan = EyePan(side, version, vergence);
        EXPECT_GE(pan, eye.link(7).min_position - 1e-12);
        EXPECT_LE(pan, eye.link(7).max_position + 1e-12);
      }
    }
  }
}

TEST(Frames, WorldFromRootMatchesIcubSim) {
  const Eigen::Isometry3d X = WorldFromRoot();
  // iCub_SIM's built-in ball: root (−0.376, 0.15, 0.0524) m is simulator (−0.15, 0.65, 0.35),
  // i.e. (x forward, y left, z up) = (0.35, −0.15, 0.65) here.
  const Eigen::Vector3d p = X * Eigen::Vector3d(-0.376, 0.15, 0.0524);
  EXPECT_LT((p - Eigen::Vector3d(0.35, -0.15, 0.65)).norm(), 1e-12);
  EXPECT_LT((X.linear().col(0) + Eigen::Vector3d::UnitX()).norm(), 1e-15);  // root x backwards
  EXPECT_LT((X.linear().col(1) + Eigen::Vector3d::UnitY()).norm(), 1e-15);  // root y right
  const IcubKinematics kin({}, RobotPlacement{Eigen::Vector3d(0.1, 0.2, 0.7)});
  EXPECT_TRUE((kin.X_WorldRoot() * kin.X_RootWorld()).isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_LT((kin.X_WorldRoot().translation() - Eigen::Vector3d(0.1, 0.2, 0.7)).norm(), 1e-15);
}

TEST(Frames, HandPoseFromBoardAngles) {
  const IcubKinematics kin;
  const TorsoAngles torso{0.1, -0.05, 0.2};
  const ArmAngles arm{-0.5, 0.6, 0.2, 1.0, 0.1, -0.2, 0.1};
  std::array<double, kArmChainLinks> q{};
  ArmChainAngles(torso, arm, q);
  EXPECT_TRUE(kin.X_RootHand(Side::kRight, torso, arm).isApprox(kin.arm(Side::kRight).EndPose(q)));
  EXPECT_TRUE(kin.X_WorldHand(Side::kRight, torso, arm)
                  .isApprox(kin.X_WorldRoot() * kin.arm(Side::kRight).EndPose(q)));
}

// The demo's left arm carries the right hand's markers mirrored and babbles at the mirrored
// head: a scene and its mirror image through the root's x–z plane.
TEST(Frames, MirroredHandPointAndHeadSeeTheLeftArmAsTheRightMirrored) {
  const IcubKinematics kin;
  const Eigen::Matrix3d M = Eigen::Vector3d(1, -1, 1).asDiagonal();
  const Eigen::Matrix3d flip_image_x = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  const TorsoAngles torso{0.0, 0.0, 0.1};
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto within = [&](const std::vector<BoardJoint>& joints, auto* q) {
    for (std::size_t j = 0; j < q->size(); ++j)
      (*q)[j] =
          joints[j].min_position + unit(rng) * (joints[j].max_position - joints[j].min_position);
  };
  for (int trial = 0; trial < 20; ++trial) {
    ArmAngles arm{};
    within(ArmBoardJoints(Side::kRight), &arm);
    const std::array<double, 3> p{unit(rng) * 0.1 - 0.05, unit(rng) * 0.1 - 0.05,
                                  unit(rng) * 0.1 - 0.05};
    const std::array<double, 3> p_left = MirroredHandPoint(p);
    const Eigen::Vector3d on_right =
        kin.X_RootHand(Side::kRight, torso, arm) * Eigen::Vector3d(p[0], p[1], p[2]);
    const Eigen::Vector3d on_left =
        kin.X_RootHand(Side::kLeft, torso, arm) * Eigen::Vector3d(p_left[0], p_left[1], p_left[2]);
    EXPECT_LT((M * on_right - on_left).norm(), 1e-12) << "trial " << trial;

    HeadAngles head{};
    within(HeadBoardJoints(), &head);
    for (Side eye : {Side::kLeft, Side::kRight}) {
      const Side other = eye == Side::kLeft ? Side::kRight : Side::kLeft;
      const Eigen::Isometry3d X = kin.X_RootCamera(eye, torso, head);
      const Eigen::Isometry3d X_mirrored = kin.X_RootCamera(other, torso, MirroredHead(head));
      EXPECT_LT((M * X.translation() - X_mirrored.translation()).norm(), 1e-12);
      EXPECT_TRUE((X_mirrored.linear().transpose() * M * X.linear()).isApprox(flip_image_x, 1e-12));
    }
  }
}

}  // namespace
}  // namespace cubreach::kinematics
