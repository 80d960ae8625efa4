#include "control/gaze/hand_gaze.h"

#include <algorithm>

namespace cubreach::control {

KinematicHandGaze::KinematicHandGaze(const kinematics::IcubKinematics& kinematics,
                                     kinematics::Side arm,
                                     const std::array<double, kinematics::kTorsoJoints>& torso,
                                     const Eigen::Vector3d& p_HandLook, const GazeController& gaze)
    : kinematics_(kinematics), arm_(arm), torso_(torso), p_HandLook_(p_HandLook), gaze_(gaze) {}

std::array<double, 6> KinematicHandGaze::HeadFor(std::span<const double, 7> arm,
                                                 const std::array<double, 6>& head) const noexcept {
  const Eigen::Vector3d p_Root = kinematics_.X_RootHand(arm_, torso_, arm) * p_HandLook_;
  const HeadVector q = gaze_.PostureLookingAt(p_Root, Eigen::Map<const HeadVector>(head.data()));
  std::array<double, 6> out{};
  for (int i = 0; i < 6; ++i) out[static_cast<std::size_t>(i)] = q(i);
  return out;
}

std::array<double, 6> KinematicHandGaze::Clamp(const std::array<double, 6>& head) const noexcept {
  std::array<double, 6> out{};
  for (int i = 0; i < 6; ++i) {
    out[static_cast<std::size_t>(i)] =
        std::clamp(head[static_cast<std::size_t>(i)], gaze_.lo()(i), gaze_.hi()(i));
  }
  return out;
}

}  // namespace cubreach::control
