#pragma once

/// @file
/// The iCub's iKin chains (arms, torso, eyes) and the mapping between the order of joints on
/// the control boards and the order of links in the chains.
///
/// Supported hardware versions: 1.x and 2.x (iKin's "right_v2", "left_v1.7", …); 3.0 is
/// refused. Board order vs chain order (iKin, `alignJointsBounds` and iKinGazeCtrl):
///   - torso board (yaw, roll, pitch) ↔ chain links (pitch, roll, yaw): link i = board 2 − i;
///   - arm board 0…6 (shoulder pitch, roll, yaw, elbow, wrist prosup, pitch, yaw) ↔ links 3…9;
///   - head board (neck pitch, roll, yaw, eyes tilt, version, vergence) ↔ eye links 3…6 and
///     eye pan (link 7) = version + vergence/2 for the LEFT eye, version − vergence/2 for the
///     RIGHT eye (the convention of iKinGazeCtrl). With the v1/v2 tables a positive eye-pan angle
///     turns an eye towards the robot's right, so positive version looks right and positive
///     vergence turns both eyes inwards (they converge); vergence 0 means parallel optical axes.
///     Positive neck pitch and eye tilt look up, positive neck yaw looks left.

#include <array>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "kinematics/dh_chain.h"

namespace cubreach::kinematics {

enum class Side { kLeft = 0, kRight = 1 };
std::string_view ToString(Side side);

/// iKin's hardware version "MAJOR.MINOR" ("2", "1.7", "2.10"; minor 10 is not minor 1).
struct HardwareVersion {
  int major{2};
  int minor{0};
  friend bool operator==(const HardwareVersion&, const HardwareVersion&) = default;
};
/// Parses "2", "2.0", "v1.7", "2.10". Throws std::invalid_argument with the text otherwise.
HardwareVersion ParseHardwareVersion(std::string_view text);
std::string ToString(const HardwareVersion& version);

inline constexpr int kTorsoJoints = 3;
inline constexpr int kArmJoints = 7;
inline constexpr int kHeadJoints = 6;
inline constexpr int kArmChainLinks = kTorsoJoints + kArmJoints;  // 10
inline constexpr int kEyeChainLinks = 8;
/// Index of the first arm link in an arm chain (links 0–2 are the torso).
inline constexpr int kFirstArmLink = 3;

/// Head board joints.
enum HeadJoint : int {
  kNeckPitch = 0,
  kNeckRoll = 1,
  kNeckYaw = 2,
  kEyesTilt = 3,
  kEyesVersion = 4,
  kEyesVergence = 5,
};

/// The 10-link arm chain (3 torso links + 7 arm links), iKin `iCubArm`. Throws
/// std::invalid_argument for an unsupported version.
DhChain MakeArm(Side side, HardwareVersion version = {});
/// The left arm is the right arm's mirror image through the root's x–z plane at equal joint
/// angles, with the hand frame's z (the palm's normal) reversed:
/// X_RootHand(left, q) = M·X_RootHand(right, q)·diag(1, 1, −1), M = diag(1, −1, 1). So a point
/// fixed at p on the right hand is at MirroredHandPoint(p) on the left hand.
inline std::array<double, 3> MirroredHandPoint(const std::array<double, 3>& p) {
  return {p[0], p[1], -p[2]};
}
/// The head posture (board order [rad]) whose eyes are `head`'s mirrored through the root's
/// x–z plane, left and right eye swapped (each image flipped left–right): neck roll, neck yaw
/// and the eyes' version change sign.
inline std::array<double, 6> MirroredHead(const std::array<double, 6>& head) {
  return {head[0], -head[1], -head[2], head[3], -head[4], head[5]};
}
/// The 3-link torso chain, iKin `iCubTorso`.
DhChain MakeTorso(HardwareVersion version = {});
/// The 8-link eye chain (3 torso links, neck pitch/roll/yaw, eye tilt, eye pan), iKin
/// `iCubEye`; the end frame is the eye's optical frame (see CameraFromEye in frames.h).
DhChain MakeEye(Side side, HardwareVersion version = {});
/// iKin `iCubHeadCenter`: the eye chain with the ±0.034 m eye offset removed (link 6 d = 0);
/// its end frame, with links 6–7 at 0, is the cyclopean point between the eyes.
DhChain MakeHeadCenter(HardwareVersion version = {});

/// A joint as a control board sees it.
struct BoardJoint {
  std::string name;
  double min_position{0.0};  ///< [rad]
  double max_position{0.0};  ///< [rad]
};

/// Arm board joints 0…6 with the chain's limits (links 3…9).
std::vector<BoardJoint> ArmBoardJoints(Side side, HardwareVersion version = {});
/// Torso board joints (yaw, roll, pitch) with the chain's limits.
std::vector<BoardJoint> TorsoBoardJoints(HardwareVersion version = {});
/// Head board joints. Neck and tilt limits are the eye chain's (links 3…6). Version is
/// limited to ±35° and vergence to [0°, 30°] so that every combination keeps each eye's pan
/// within its link limits of ±50° (|version| + vergence/2 ≤ 50°) and the eyes never diverge.
std::vector<BoardJoint> HeadBoardJoints(HardwareVersion version = {});

/// Chain angles (10) of an arm chain from the torso board (3) and arm board (7) angles.
void ArmChainAngles(std::span<const double, kTorsoJoints> torso_board,
                    std::span<const double, kArmJoints> arm_board,
                    std::span<double, kArmChainLinks> chain);
/// Torso and arm board angles back from arm chain angles.
void ArmBoardAngles(std::span<const double, kArmChainLinks> chain,
                    std::span<double, kTorsoJoints> torso_board,
                    std::span<double, kArmJoints> arm_board);
/// Torso chain angles (pitch, roll, yaw) from the torso board (yaw, roll, pitch), and back
/// (the mapping is its own inverse).
void TorsoChainAngles(std::span<const double, kTorsoJoints> torso_board,
                      std::span<double, kTorsoJoints> chain);
/// Chain angles (8) of `eye`'s chain from torso and head board angles.
void EyeChainAngles(Side eye, std::span<const double, kTorsoJoints> torso_board,
                    std::span<const double, kHeadJoints> head_board,
                    std::span<double, kEyeChainLinks> chain);
/// Eye pan angle of `eye` from version and vergence.
inline double EyePan(Side eye, double version, double vergence) {
  return eye == Side::kLeft ? version + 0.5 * vergence : version - 0.5 * vergence;
}
/// Version and vergence from the two eye pans: {(l + r)/2, l − r}.
inline std::array<double, 2> VersionVergence(double left_pan, double right_pan) {
  return {0.5 * (left_pan + right_pan), left_pan - right_pan};
}

}  // namespace cubreach::kinematics
