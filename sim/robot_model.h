#pragma once

/// @file
/// The simulated robot as rigid bodies, shapes and hinges, derived from the iKin chains: what
/// the ODE world instantiates and the renderer draws. No ODE here.
///
/// Each moving body carries the DH frame of the link it is (frame i of the arm chain for arm
/// link i, frame i of the eye chains for the neck and eyes, frame i of the torso chain for
/// the torso), and its shapes are given in that frame. Joint i of a chain turns body i about the
/// z axis of frame i−1, through its origin, exactly as the DH table says; so a body's pose is
/// the chain's forward kinematics as long as the hinges hold.

#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "kinematics/frames.h"
#include "sim/scenario.h"

namespace cubreach::sim {

enum class ShapeKind { kBox, kSphere, kCylinder, kCapsule };

/// What a shape is, for ground truth and the renderer.
enum class ShapeRole { kLink, kMarker, kEye, kPupil, kTable, kBall, kObject, kPole, kBoard };

struct Shape {
  ShapeKind kind{ShapeKind::kBox};
  /// box: full extents (x, y, z); sphere: (radius, –, –); cylinder and capsule: (radius,
  /// length of the axis, –), the axis along local z (a capsule adds hemispheres beyond it).
  Eigen::Vector3d size{0.0, 0.0, 0.0};
  Eigen::Isometry3d X_FrameShape{Eigen::Isometry3d::Identity()};  ///< in its body's frame
  Colour colour{};
  ShapeRole role{ShapeRole::kLink};
  int index{0};            ///< marker index for kMarker, eye (0 left, 1 right) for kEye/kPupil
  bool collides{true};     ///< takes part in contacts with the environment
  bool visible{true};      ///< drawn by the renderer
  double density{1000.0};  ///< [kg/m³], relative weight of the shape within its body
};

/// A hinge: its joint turns `body` relative to `parent` about `axis_World` through
/// `anchor_World` (both at the initial pose), positive by the right-hand rule.
struct HingeSpec {
  std::string name;
  int body{-1};
  int parent{-1};  ///< −1: the static base
  Eigen::Vector3d anchor_World{0, 0, 0};
  Eigen::Vector3d axis_World{0, 0, 1};
  double initial{0.0};       ///< joint angle at the initial pose [rad]
  double min_position{0.0};  ///< [rad] the link's limits (the stops go inside by the margin)
  double max_position{0.0};
};

struct BodySpec {
  std::string name;
  /// Static bodies (the pole and pelvis, a locked torso) are part of the base.
  bool fixed{false};
  Eigen::Isometry3d X_WorldFrame{Eigen::Isometry3d::Identity()};  ///< at the initial pose
  double mass{0.1};  ///< [kg], distributed over the shapes by their density × volume
  std::vector<Shape> shapes;
};

/// Indices of notable bodies and hinges in a RobotModel.
struct RobotLayout {
  std::array<int, 3> torso_hinges{-1, -1, -1};  ///< chain order: pitch, roll, yaw
  std::array<int, 7> right_arm_hinges{};        ///< board order
  std::array<int, 7> left_arm_hinges{-1, -1, -1, -1, -1, -1, -1};
  std::array<int, 4> head_hinges{};     ///< neck pitch, roll, yaw, eyes tilt
  std::array<int, 2> eye_pan_hinges{};  ///< left, right
  int right_hand_body{-1};
  int left_hand_body{-1};
  std::array<int, 2> eye_bodies{-1, -1};
};

struct RobotModel {
  std::vector<BodySpec> bodies;
  std::vector<HingeSpec> hinges;
  RobotLayout layout;
};

/// Builds the robot of `config` at its initial pose. Throws std::invalid_argument for an
/// unsupported hardware version.
RobotModel BuildRobotModel(const RobotConfig& config, const kinematics::IcubKinematics& kin);

/// Volume of a shape [m³].
double ShapeVolume(const Shape& shape);

}  // namespace cubreach::sim
