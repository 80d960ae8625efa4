#pragma once

/// @file
/// What leaves the physics for the renderer and for tests: the scene's shapes (once), their
/// poses at an instant, and the ground truth at that instant. Plain data; the renderer needs
/// nothing else, so rendering can run on another thread from stepping.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hal/stereo_camera.h"
#include "kinematics/camera.h"
#include "kinematics/icub.h"
#include "sim/robot_model.h"
#include "sim/scenario.h"

namespace cubreach::sim {

/// A shape and the moving body it belongs to.
struct SceneShape {
  Shape shape;   ///< X_FrameShape is relative to its body's frame, or to the world if body < 0
  int body{-1};  ///< index into ScenePose::X_WorldBody, −1 = static
};

/// Everything the renderer needs to know once.
struct SceneDescription {
  std::vector<SceneShape> shapes;
  int num_bodies{0};
  FloorConfig floor{};
  LightingConfig lighting{};
  EyeCameraConfig cameras{};
  hal::CameraIntrinsics eye_intrinsics{};
  WorldCameraConfig world_camera{};
};

/// Poses at one instant. Sized once (SceneDescription::num_bodies) and filled in place.
struct ScenePose {
  std::int64_t time_ns{0};
  std::vector<Eigen::Isometry3d> X_WorldBody;
  /// The eye cameras (OpenCV frame: z forward, x right, y down), from the head kinematics and
  /// the encoders: left, right.
  std::array<Eigen::Isometry3d, 2> X_WorldCamera{Eigen::Isometry3d::Identity(),
                                                 Eigen::Isometry3d::Identity()};
};

/// A point's truth: where it is and where it appears in each eye (0 left, 1 right).
struct PointTruth {
  Eigen::Vector3d p_World{0, 0, 0};
  std::array<Eigen::Vector2d, 2> uv{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};  ///< [px]
  std::array<bool, 2> in_front{false, false};    ///< ahead of the camera
  std::array<bool, 2> in_image{false, false};    ///< projects inside the image
  std::array<bool, 2> unoccluded{false, false};  ///< nothing between the eye and the point
  bool visible(hal::Eye eye) const {
    const auto e = static_cast<std::size_t>(eye);
    return in_front[e] && in_image[e] && unoccluded[e];
  }
};

struct MarkerTruth : PointTruth {
  std::string name;
  Eigen::Vector3d p_Hand{0, 0, 0};  ///< the marker's configured position in the hand frame
  double radius{0.0};
};

struct BallTruth : PointTruth {
  bool present{false};
  double radius{0.0};
  /// The exact outline of the ball in each eye (its centre is the silhouette's centroid, which
  /// differs from uv, the projection of the centre, off the optical axis).
  std::array<kinematics::ImageEllipse, 2> outline{};
  std::array<bool, 2> outline_valid{false, false};
};

/// Ground truth at one instant. Sized at construction (markers) and filled in place.
struct GroundTruth {
  std::int64_t time_ns{0};
  hal::CameraIntrinsics intrinsics{};
  std::array<Eigen::Isometry3d, 2> X_WorldCamera{Eigen::Isometry3d::Identity(),
                                                 Eigen::Isometry3d::Identity()};
  Eigen::Isometry3d X_WorldHand{Eigen::Isometry3d::Identity()};  ///< of the right hand, physics
  std::array<double, 3> torso{};                                 ///< encoders, board order [rad]
  std::array<double, 7> right_arm{};                             ///< encoders, board order [rad]
  std::array<double, 6> head{};                                  ///< encoders, board order [rad]
  BallTruth ball{};
  std::vector<MarkerTruth> markers;  ///< on the right hand
  /// The left hand's, when the left arm is simulated (else identity, zeros and empty): its
  /// markers are the right hand's mirrored (MirroredMarkerPosition).
  Eigen::Isometry3d X_WorldLeftHand{Eigen::Isometry3d::Identity()};
  std::array<double, 7> left_arm{};
  std::vector<MarkerTruth> left_markers;

  const std::vector<MarkerTruth>& hand_markers(kinematics::Side side) const {
    return side == kinematics::Side::kLeft ? left_markers : markers;
  }
  const Eigen::Isometry3d& X_WorldHandOf(kinematics::Side side) const {
    return side == kinematics::Side::kLeft ? X_WorldLeftHand : X_WorldHand;
  }
  const std::array<double, 7>& arm(kinematics::Side side) const {
    return side == kinematics::Side::kLeft ? left_arm : right_arm;
  }
};

}  // namespace cubreach::sim
