#include "kinematics/icub.h"

#include <charconv>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::kinematics {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double Deg(double degrees) {
  return degrees * kPi / 180.0;
}

DhLink Link(std::string name, double a, double d, double alpha, double offset, double min_deg,
            double max_deg) {
  return DhLink{std::move(name), a, d, alpha, offset, Deg(min_deg), Deg(max_deg)};
}

/// H0 of every v < 3 chain: the first joint axis z_{-1} is −y_root (towards the robot's
/// left), x_{-1} is z_root (up).
Eigen::Isometry3d RootH0() {
  Eigen::Isometry3d H0 = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R;
  R << 0, -1, 0,  //
      0, 0, -1,   //
      1, 0, 0;
  H0.linear() = R;
  return H0;
}

void RequireSupported(const HardwareVersion& version, std::string_view chain) {
  if (version.major < 1 || version.major > 2) {
    throw std::invalid_argument(fmt::format(
        "{}: hardware version {} is not supported (1.x and 2.x are)", chain, ToString(version)));
  }
}

// Torso links 0 and 1, common to every v < 3 chain.
void AddTorsoPitchRoll(std::vector<DhLink>* links) {
  links->push_back(Link("torso_pitch", 0.032, 0.0, kPi / 2, 0.0, -22.0, 84.0));
  links->push_back(Link("torso_roll", 0.0, -0.0055, kPi / 2, -kPi / 2, -39.0, 39.0));
}

}  // namespace

std::string_view ToString(Side side) {
  return side == Side::kLeft ? "left" : "right";
}

HardwareVersion ParseHardwareVersion(std::string_view text) {
  std::string_view s = text;
  if (!s.empty() && (s.front() == 'v' || s.front() == 'V')) s.remove_prefix(1);
  HardwareVersion v{0, 0};
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v.major);
  bool ok = ec == std::errc() && p != s.data();
  if (ok && p != end) {
    ok = *p == '.';
    const char* minor_begin = p + 1;
    if (ok) {
      auto [p2, ec2] = std::from_chars(minor_begin, end, v.minor);
      ok = ec2 == std::errc() && p2 == end && p2 != minor_begin;
    }
  }
  if (!ok || v.major < 0 || v.minor < 0) {
    throw std::invalid_argument(fmt::format(
        "'{}' is not a hardware version (expected MAJOR[.MINOR], e.g. 2 or 1.7)", text));
  }
  return v;
}

std::string ToString(const HardwareVersion& version) {
  return fmt::format("{}.{}", version.major, version.minor);
}

DhChain MakeArm(Side side, HardwareVersion version) {
  RequireSupported(version, "arm chain");
  const bool v17 = version.major >= 2 || version.minor >= 7;
  const bool v2 = version.major >= 2;
  std::vector<DhLink> links;
  AddTorsoPitchRoll(&links);
  if (side == Side::kRight) {
    links.push_back(Link("torso_yaw", -0.0233647, -0.1433, kPi / 2, Deg(-105.0), -59.0, 59.0));
    links.push_back(Link("r_shoulder_pitch", 0.0, -0.10774, kPi / 2, -kPi / 2, -95.5, 5.0));
    links.push_back(Link("r_shoulder_roll", 0.0, 0.0, -kPi / 2, -kPi / 2, 0.0, 160.8));
    links.push_back(Link("r_shoulder_yaw", -0.015, -0.15228, -kPi / 2, Deg(-105.0), -37.0, 100.0));
    links.push_back(Link("r_elbow", 0.015, 0.0, kPi / 2, 0.0, 5.5, 106.0));
    links.push_back(
        Link("r_wrist_prosup", 0.0, v17 ? -0.1413 : -0.1373, kPi / 2, -kPi / 2, -50.0, 50.0));
    links.push_back(Link("r_wrist_pitch", 0.0, 0.0, kPi / 2, kPi / 2, -65.0, 10.0));
    links.push_back(Link("r_wrist_yaw", 0.0625, v2 ? 0.02598 : 0.016, 0.0, kPi, -25.0, 25.0));
  } else {
    links.push_back(Link("torso_yaw", 0.0233647, -0.1433, -kPi / 2, Deg(105.0), -59.0, 59.0));
    links.push_back(Link("l_shoulder_pitch", 0.0, 0.10774, -kPi / 2, kPi / 2, -95.5, 5.0));
    links.push_back(Link("l_shoulder_roll", 0.0, 0.0, kPi / 2, -kPi / 2, 0.0, 160.8));
    links.push_back(Link("l_shoulder_yaw", 0.015, 0.15228, -kPi / 2, Deg(75.0), -37.0, 100.0));
    links.push_back(Link("l_elbow", -0.015, 0.0, kPi / 2, 0.0, 5.5, 106.0));
    links.push_back(
        Link("l_wrist_prosup", 0.0, v17 ? 0.1413 : 0.1373, kPi / 2, -kPi / 2, -50.0, 50.0));
    links.push_back(Link("l_wrist_pitch", 0.0, 0.0, kPi / 2, kPi / 2, -65.0, 10.0));
    links.push_back(Link("l_wrist_yaw", 0.0625, v2 ? -0.02598 : -0.016, 0.0, 0.0, -25.0, 25.0));
  }
  return DhChain(fmt::format("{}_arm_v{}", ToString(side), ToString(version)), RootH0(),
                 std::move(links));
}

DhChain MakeTorso(HardwareVersion version) {
  RequireSupported(version, "torso chain");
  std::vector<DhLink> links;
  AddTorsoPitchRoll(&links);
  links.push_back(Link("torso_yaw", 0.00231, -0.1933, -kPi / 2, -kPi / 2, -59.0, 59.0));
  return DhChain(fmt::format("torso_v{}", ToString(version)), RootH0(), std::move(links));
}

namespace {
DhChain MakeEyeChain(Side side, HardwareVersion version, bool head_centre) {
  RequireSupported(version, head_centre ? "head-centre chain" : "eye chain");
  std::vector<DhLink> links;
  AddTorsoPitchRoll(&links);
  Eigen::Isometry3d HN = Eigen::Isometry3d::Identity();
  if (version.major < 2) {
    links.push_back(Link("torso_yaw", 0.00231, -0.1933, -kPi / 2, -kPi / 2, -59.0, 59.0));
    links.push_back(Link("neck_pitch", 0.033, 0.0, kPi / 2, kPi / 2, -40.0, 30.0));
    links.push_back(Link("neck_roll", 0.0, 0.001, -kPi / 2, -kPi / 2, -70.0, 60.0));
    links.push_back(Link("neck_yaw", -0.054, 0.0825, -kPi / 2, kPi / 2, -55.0, 55.0));
  } else {
    const bool v210 = version.minor == 10;
    links.push_back(
        Link("torso_yaw", v210 ? 0.0053 : 0.0, -0.2233, -kPi / 2, -kPi / 2, -59.0, 59.0));
    links.push_back(Link("neck_pitch", v210 ? 0.0110 : 0.0095, 0.0, kPi / 2, kPi / 2, -40.0, 30.0));
    links.push_back(Link("neck_roll", 0.0, 0.0, -kPi / 2, -kPi / 2, -70.0, 60.0));
    links.push_back(Link("neck_yaw", v210 ? -0.0510 : -0.0509, v210 ? 0.08052 : 0.08205, -kPi / 2,
                         kPi / 2, -55.0, 55.0));
    if (v210) HN.translation().z() = -9.83e-3;
    if (version.minor == 8) HN.translation().z() = -0.01;
  }
  const double eye_offset = head_centre ? 0.0 : (side == Side::kLeft ? -0.034 : 0.034);
  links.push_back(Link("eyes_tilt", 0.0, eye_offset, -kPi / 2, 0.0, -35.0, 15.0));
  links.push_back(Link(side == Side::kLeft ? "l_eye_pan" : "r_eye_pan", 0.0, 0.0, kPi / 2, -kPi / 2,
                       -50.0, 50.0));
  const std::string name = head_centre
                               ? fmt::format("head_centre_v{}", ToString(version))
                               : fmt::format("{}_eye_v{}", ToString(side), ToString(version));
  return DhChain(name, RootH0(), std::move(links), HN);
}
}  // namespace

DhChain MakeEye(Side side, HardwareVersion version) {
  return MakeEyeChain(side, version, false);
}

DhChain MakeHeadCenter(HardwareVersion version) {
  return MakeEyeChain(Side::kRight, version, true);
}

std::vector<BoardJoint> ArmBoardJoints(Side side, HardwareVersion version) {
  const DhChain chain = MakeArm(side, version);
  std::vector<BoardJoint> joints;
  for (int i = kFirstArmLink; i < chain.num_links(); ++i) {
    const DhLink& l = chain.link(i);
    joints.push_back({l.name, l.min_position, l.max_position});
  }
  return joints;
}

std::vector<BoardJoint> TorsoBoardJoints(HardwareVersion version) {
  const DhChain chain = MakeTorso(version);
  std::vector<BoardJoint> joints;
  for (int i = kTorsoJoints - 1; i >= 0; --i) {
    const DhLink& l = chain.link(i);
    joints.push_back({l.name, l.min_position, l.max_position});
  }
  return joints;
}

std::vector<BoardJoint> HeadBoardJoints(HardwareVersion version) {
  const DhChain chain = MakeEye(Side::kLeft, version);
  std::vector<BoardJoint> joints;
  for (int i = 3; i <= 6; ++i) {
    const DhLink& l = chain.link(i);
    joints.push_back({l.name, l.min_position, l.max_position});
  }
  joints.push_back({"eyes_version", Deg(-35.0), Deg(35.0)});
  joints.push_back({"eyes_vergence", 0.0, Deg(30.0)});
  return joints;
}

void ArmChainAngles(std::span<const double, kTorsoJoints> torso_board,
                    std::span<const double, kArmJoints> arm_board,
                    std::span<double, kArmChainLinks> chain) {
  for (std::size_t i = 0; i < kTorsoJoints; ++i) chain[i] = torso_board[kTorsoJoints - 1 - i];
  for (std::size_t i = 0; i < kArmJoints; ++i) chain[kTorsoJoints + i] = arm_board[i];
}

void ArmBoardAngles(std::span<const double, kArmChainLinks> chain,
                    std::span<double, kTorsoJoints> torso_board,
                    std::span<double, kArmJoints> arm_board) {
  for (std::size_t i = 0; i < kTorsoJoints; ++i) torso_board[kTorsoJoints - 1 - i] = chain[i];
  for (std::size_t i = 0; i < kArmJoints; ++i) arm_board[i] = chain[kTorsoJoints + i];
}

void TorsoChainAngles(std::span<const double, kTorsoJoints> torso_board,
                      std::span<double, kTorsoJoints> chain) {
  const double yaw = torso_board[0], roll = torso_board[1], pitch = torso_board[2];
  chain[0] = pitch;
  chain[1] = roll;
  chain[2] = yaw;
}

void EyeChainAngles(Side eye, std::span<const double, kTorsoJoints> torso_board,
                    std::span<const double, kHeadJoints> head_board,
                    std::span<double, kEyeChainLinks> chain) {
  for (std::size_t i = 0; i < kTorsoJoints; ++i) chain[i] = torso_board[kTorsoJoints - 1 - i];
  for (std::size_t i = 0; i < 4; ++i) chain[kTorsoJoints + i] = head_board[i];
  chain[7] = EyePan(eye, head_board[kEyesVersion], head_board[kEyesVergence]);
}

}  // namespace cubreach::kinematics
