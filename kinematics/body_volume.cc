#include "kinematics/body_volume.h"

#include <algorithm>
#include <cmath>

namespace cubreach::kinematics {
namespace {

Eigen::Vector3d Vec(const std::array<double, 3>& v) {
  return {v[0], v[1], v[2]};
}

// The distance from a point to the box (0 inside), in the box's frame.
double PointBoxDistance(const Eigen::Vector3d& p_Box, const Eigen::Vector3d& half) {
  const Eigen::Vector3d outside = (p_Box.cwiseAbs() - half).cwiseMax(0.0);
  return outside.norm();
}

// Where `box_at_zero` (root frame, the chain at zero angles) is with frame `frame` of `chain`
// at `q`: the box rides on that frame.
OrientedBox RidingBox(const DhChain& chain, std::span<const double> q, int frame,
                      const std::array<double, 3>& min, const std::array<double, 3>& max) {
  constexpr std::size_t kMaxFrames = 12;
  std::array<Eigen::Isometry3d, kMaxFrames> posed{}, zero{};
  const std::array<double, kMaxFrames> zeros{};
  const std::size_t n = q.size() + 2;
  OrientedBox box = BoxBetween(Vec(min), Vec(max));
  if (n > kMaxFrames || !chain.AllFramePoses(q, std::span<Eigen::Isometry3d>(posed.data(), n)) ||
      !chain.AllFramePoses(std::span<const double>(zeros.data(), q.size()),
                           std::span<Eigen::Isometry3d>(zero.data(), n))) {
    return box;
  }
  const auto k = static_cast<std::size_t>(frame) + 1;
  box.X_RootBox = posed[k] * zero[k].inverse() * box.X_RootBox;
  return box;
}

}  // namespace

OrientedBox BoxBetween(const Eigen::Vector3d& min, const Eigen::Vector3d& max) {
  OrientedBox box;
  box.X_RootBox.translation() = 0.5 * (min + max);
  box.half_extents = 0.5 * (max - min).cwiseAbs();
  return box;
}

double Distance(const Capsule& capsule, const OrientedBox& box) noexcept {
  const Eigen::Isometry3d X_BoxRoot = box.X_RootBox.inverse();
  const Eigen::Vector3d a = X_BoxRoot * capsule.a;
  const Eigen::Vector3d ab = X_BoxRoot.linear() * (capsule.b - capsule.a);
  auto f = [&](double t) { return PointBoxDistance(a + t * ab, box.half_extents); };
  // Golden-section search for the minimum of a convex function on [0, 1].
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  const double length = ab.norm();
  while ((hi - lo) * length > 1e-5) {
    if (f1 < f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = f(x2);
    }
  }
  const double d = std::min({f(0.0), f(1.0), f1, f2});
  return std::max(0.0, d - capsule.radius);
}

const char* ToString(ArmPart part) {
  switch (part) {
    case ArmPart::kUpperArm:
      return "upper arm";
    case ArmPart::kForearm:
      return "forearm";
    case ArmPart::kHand:
      return "hand";
  }
  return "?";
}

std::array<Capsule, kNumArmCapsules> ArmVolume(const IcubKinematics& kin, Side side,
                                               std::span<const double, kTorsoJoints> torso,
                                               std::span<const double, kArmJoints> arm) noexcept {
  using G = BodyGeometry;
  std::array<double, kArmChainLinks> q{};
  ArmChainAngles(torso, arm, q);
  const DhChain& chain = kin.arm(side);
  std::array<Eigen::Isometry3d, kArmChainLinks + 2> F{};
  std::array<Capsule, kNumArmCapsules> parts{};
  if (!chain.AllFramePoses(q, F)) return parts;
  // F[k] is frame k − 1. The upper arm lies on joint 5's axis (frame 4's z) from frame 4's
  // origin to the elbow, the forearm on joint 7's axis (frame 6's z) to the wrist.
  Capsule& upper = parts[0];
  upper.a = F[5].translation();
  upper.b = upper.a + chain.link(5).d * F[5].linear().col(2);
  upper.radius = G::kUpperArmRadius;
  Capsule& fore = parts[1];
  fore.a = F[7].translation();
  fore.b = fore.a + chain.link(7).d * F[7].linear().col(2);
  fore.radius = G::kForearmRadius;
  const double z = side == Side::kRight ? G::kHandAxisZ : -G::kHandAxisZ;
  for (std::size_t h = 0; h < 2; ++h) {
    const double y = h == 0 ? -G::kHandAxisY : G::kHandAxisY;
    Capsule& hand = parts[2 + h];
    hand.a = F[10] * Eigen::Vector3d(G::kHandBackX, y, z);
    hand.b = F[10] * Eigen::Vector3d(G::kHandFrontX, y, z);
    hand.radius = G::kHandRadius;
  }
  return parts;
}

OrientedBox ChestVolume(const IcubKinematics& kin,
                        std::span<const double, kTorsoJoints> torso) noexcept {
  std::array<double, kTorsoJoints> q{};
  TorsoChainAngles(torso, q);
  // The chest rides on the torso chain's last link (frame 2).
  return RidingBox(kin.torso(), q, 2, BodyGeometry::kChestMin, BodyGeometry::kChestMax);
}

OrientedBox HeadVolume(const IcubKinematics& kin, std::span<const double, kTorsoJoints> torso,
                       std::span<const double, kHeadJoints> head) noexcept {
  std::array<double, kEyeChainLinks> q{};
  EyeChainAngles(Side::kLeft, torso, head, q);
  // The head rides on the neck-yaw link (frame 5 of the eye chains; the eyes' links after it).
  return RidingBox(kin.eye(Side::kLeft), q, 5, BodyGeometry::kHeadMin, BodyGeometry::kHeadMax);
}

}  // namespace cubreach::kinematics
