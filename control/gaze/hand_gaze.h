#pragma once

/// @file
/// Where the head looks for the hand while babbling (BabblingConfig::gaze_follows_hand): the
/// hand's position at an arm posture from the arm's known kinematics, and the head posture that
/// centres it in both eyes from the gaze's own law (GazeController::PostureLookingAt). The
/// kinematics only aim the eyes, as the capsules of a safety check would guard motion; what the
/// robot learns from the images stays the learnt model's.

#include <array>
#include <span>

#include <Eigen/Core>

#include "control/babbling/babbler.h"
#include "control/gaze/gaze_controller.h"
#include "kinematics/frames.h"

namespace cubreach::control {

/// Not copyable through the interface; real-time safe after construction.
class KinematicHandGaze final : public HandGazeAim {
 public:
  /// `p_HandLook`: the point of the hand to look at, in the hand frame [m] (e.g. the markers'
  /// centroid). `gaze` must be configured (its kinematics, torso, intrinsics and head box are
  /// used). Not real-time (copies).
  KinematicHandGaze(const kinematics::IcubKinematics& kinematics, kinematics::Side arm,
                    const std::array<double, kinematics::kTorsoJoints>& torso,
                    const Eigen::Vector3d& p_HandLook, const GazeController& gaze);

  std::array<double, 6> HeadFor(std::span<const double, 7> arm,
                                const std::array<double, 6>& head) const noexcept override;
  /// Within the gaze's head box.
  std::array<double, 6> Clamp(const std::array<double, 6>& head) const noexcept override;

 private:
  kinematics::IcubKinematics kinematics_;
  kinematics::Side arm_;
  std::array<double, kinematics::kTorsoJoints> torso_;
  Eigen::Vector3d p_HandLook_;
  GazeController gaze_;
};

}  // namespace cubreach::control
