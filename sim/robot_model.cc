#include "sim/robot_model.h"

#include <cmath>
#include <numbers>

#include "kinematics/body_volume.h"

namespace cubreach::sim {

namespace {

using kinematics::DhChain;
using kinematics::Side;
using Geometry = kinematics::BodyGeometry;

Eigen::Vector3d Vec(const std::array<double, 3>& v) {
  return {v[0], v[1], v[2]};
}

constexpr double kPi = std::numbers::pi;
double Rad(double deg) {
  return deg * kPi / 180.0;
}

const Colour kDark{0.25, 0.25, 0.28};
const Colour kHandColour{0.72, 0.66, 0.6};
const Colour kWhite{0.97, 0.97, 0.97};
const Colour kBlack{0.03, 0.03, 0.03};
const Colour kPoleColour{0.3, 0.3, 0.33};

/// Frame poses of a chain at angles q, in the root frame: frames[i + 1] is frame i.
std::vector<Eigen::Isometry3d> Frames(const DhChain& chain, const std::vector<double>& q) {
  std::vector<Eigen::Isometry3d> frames(static_cast<std::size_t>(chain.num_links()) + 2);
  chain.AllFramePoses(q, frames);
  return frames;
}

Shape Box(const Eigen::Isometry3d& X_FrameRoot, const Eigen::Vector3d& lo_root,
          const Eigen::Vector3d& hi_root, Colour colour) {
  // Boxes are axis-aligned in the root frame at the reference pose.
  Shape s;
  s.kind = ShapeKind::kBox;
  s.size = (hi_root - lo_root).cwiseAbs();
  s.X_FrameShape = X_FrameRoot * Eigen::Translation3d(0.5 * (lo_root + hi_root));
  s.colour = colour;
  return s;
}

Shape Sphere(const Eigen::Isometry3d& X_FrameRoot, const Eigen::Vector3d& p_root, double radius,
             Colour colour, bool visible = true) {
  Shape s;
  s.kind = ShapeKind::kSphere;
  s.size = Eigen::Vector3d(radius, 0, 0);
  s.X_FrameShape = Eigen::Isometry3d(X_FrameRoot.linear());
  s.X_FrameShape.translation() = X_FrameRoot * p_root;
  s.colour = colour;
  s.visible = visible;
  return s;
}

/// A capsule or cylinder from p0 to p1 (root coordinates at the reference pose).
Shape Between(ShapeKind kind, const Eigen::Isometry3d& X_FrameRoot, const Eigen::Vector3d& p0_root,
              const Eigen::Vector3d& p1_root, double radius, Colour colour) {
  const Eigen::Vector3d p0 = X_FrameRoot * p0_root, p1 = X_FrameRoot * p1_root;
  const Eigen::Vector3d axis = p1 - p0;
  Shape s;
  s.kind = kind;
  s.size = Eigen::Vector3d(radius, axis.norm(), 0);
  s.X_FrameShape = Eigen::Isometry3d::Identity();
  s.X_FrameShape.linear() =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis.normalized())
          .toRotationMatrix();
  s.X_FrameShape.translation() = 0.5 * (p0 + p1);
  s.colour = colour;
  return s;
}

/// Shapes given directly in the body's frame.
Shape LocalBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, Colour colour) {
  Shape s;
  s.kind = ShapeKind::kBox;
  s.size = size;
  s.X_FrameShape = Eigen::Isometry3d(Eigen::Translation3d(centre));
  s.colour = colour;
  return s;
}

Shape LocalSphere(const Eigen::Vector3d& centre, double radius, Colour colour) {
  Shape s;
  s.kind = ShapeKind::kSphere;
  s.size = Eigen::Vector3d(radius, 0, 0);
  s.X_FrameShape = Eigen::Isometry3d(Eigen::Translation3d(centre));
  s.colour = colour;
  return s;
}

class Builder {
 public:
  Builder(const RobotConfig& config, const kinematics::IcubKinematics& kin)
      : config_(config), kin_(kin), X_WorldRoot_(kin.X_WorldRoot()) {}

  RobotModel Build() {
    const std::array<double, 3> torso_board{Rad(config_.torso_deg[0]), Rad(config_.torso_deg[1]),
                                            Rad(config_.torso_deg[2])};
    kinematics::TorsoChainAngles(torso_board, torso_chain_);
    AddBase();
    AddTorso();
    AddArm(Side::kRight, config_.right_arm_deg);
    if (config_.left_arm) AddArm(Side::kLeft, config_.left_arm_deg);
    AddHead();
    return std::move(model_);
  }

 private:
  int AddBody(BodySpec body) {
    model_.bodies.push_back(std::move(body));
    return static_cast<int>(model_.bodies.size()) - 1;
  }

  int AddHinge(const std::string& name, int body, int parent,
               const Eigen::Isometry3d& X_RootAxisFrame, double initial,
               const kinematics::DhLink& link) {
    HingeSpec h;
    h.name = name;
    h.body = body;
    h.parent = parent;
    const Eigen::Isometry3d X = X_WorldRoot_ * X_RootAxisFrame;
    h.anchor_World = X.translation();
    h.axis_World = X.linear().col(2);
    h.initial = initial;
    h.min_position = link.min_position;
    h.max_position = link.max_position;
    model_.hinges.push_back(h);
    return static_cast<int>(model_.hinges.size()) - 1;
  }

  void AddBase() {
    BodySpec base;
    base.name = "base";
    base.fixed = true;
    base.X_WorldFrame = X_WorldRoot_;  // the base frame is the root frame
    base.mass = 10.0;
    const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
    base.shapes.push_back(Box(I, {-0.06, -0.09, -0.09}, {0.06, 0.09, -0.005}, config_.colour));
    // The pole: from the floor to the pelvis, at the world origin.
    const Eigen::Isometry3d X_RootWorld = X_WorldRoot_.inverse();
    const double pelvis_bottom = X_WorldRoot_.translation().z() - 0.09;
    Shape pole = Between(ShapeKind::kCylinder, X_RootWorld, {0, 0, 0}, {0, 0, pelvis_bottom}, 0.035,
                         kPoleColour);
    pole.role = ShapeRole::kPole;
    base.shapes.push_back(pole);
    Shape foot =
        Between(ShapeKind::kCylinder, X_RootWorld, {0, 0, 0}, {0, 0, 0.02}, 0.2, kPoleColour);
    foot.role = ShapeRole::kPole;
    base.shapes.push_back(foot);
    base_ = AddBody(std::move(base));
  }

  void AddTorso() {
    const DhChain& torso = kin_.torso();
    const std::vector<double> q0(3, 0.0);
    const std::vector<double> qi(torso_chain_.begin(), torso_chain_.end());
    const auto ref = Frames(torso, q0), init = Frames(torso, qi);
    const bool fixed = config_.torso_locked;
    const std::array<std::string, 3> names{"torso_pitch", "torso_roll", "chest"};
    const std::array<double, 3> masses{0.3, 1.0, 4.0};
    int parent = base_;
    for (int i = 0; i < 3; ++i) {
      BodySpec b;
      b.name = names[static_cast<std::size_t>(i)];
      b.fixed = fixed;
      const auto k = static_cast<std::size_t>(i) + 1;
      b.X_WorldFrame = X_WorldRoot_ * init[k];
      b.mass = masses[static_cast<std::size_t>(i)];
      const Eigen::Isometry3d X_FrameRoot = ref[k].inverse();
      if (i == 0) {
        b.shapes.push_back(Sphere(X_FrameRoot, {0, 0, 0}, 0.03, kDark, false));
      } else if (i == 1) {
        b.shapes.push_back(Box(X_FrameRoot, {-0.055, -0.07, -0.004}, {0.05, 0.07, 0.045}, kDark));
      } else {
        b.shapes.push_back(
            Box(X_FrameRoot, Vec(Geometry::kChestMin), Vec(Geometry::kChestMax), config_.colour));
        b.shapes.push_back(Between(ShapeKind::kCapsule, X_FrameRoot, {-0.01, -0.085, 0.178},
                                   {-0.01, 0.085, 0.178}, 0.028, config_.colour));
      }
      const int body = AddBody(std::move(b));
      if (!fixed) {
        model_.layout.torso_hinges[static_cast<std::size_t>(i)] =
            AddHinge(torso.link(i).name, body, parent, init[k - 1], qi[k - 1], torso.link(i));
      }
      parent = body;
    }
    chest_ = parent;
  }

  void AddArm(Side side, const std::array<double, 7>& arm_deg) {
    const DhChain& arm = kin_.arm(side);
    std::array<double, 7> arm_board{};
    for (std::size_t i = 0; i < 7; ++i) arm_board[i] = Rad(arm_deg[i]);
    const std::array<double, 3> torso_board{Rad(config_.torso_deg[0]), Rad(config_.torso_deg[1]),
                                            Rad(config_.torso_deg[2])};
    std::array<double, 10> chain{};
    kinematics::ArmChainAngles(torso_board, arm_board, chain);
    const std::vector<double> qi(chain.begin(), chain.end());
    const std::vector<double> q0(10, 0.0);
    const auto ref = Frames(arm, q0), init = Frames(arm, qi);
    auto F = [&](int frame) { return ref[static_cast<std::size_t>(frame) + 1]; };
    const double s = side == Side::kRight ? 1.0 : -1.0;  // the palm is on +z (right), −z (left)
    const std::array<double, 7> masses{0.15, 0.15, 0.9, 0.6, 0.08, 0.05, 0.3};
    int parent = chest_;
    for (int j = kinematics::kFirstArmLink; j < arm.num_links(); ++j) {
      BodySpec b;
      b.name = arm.link(j).name;
      b.X_WorldFrame = X_WorldRoot_ * init[static_cast<std::size_t>(j) + 1];
      b.mass = masses[static_cast<std::size_t>(j - kinematics::kFirstArmLink)];
      const Eigen::Isometry3d X_FrameRoot = F(j).inverse();
      switch (j) {
        case 3:  // shoulder
          b.shapes.push_back(Sphere(X_FrameRoot, F(3).translation(), 0.034, config_.colour));
          break;
        case 4:
          b.shapes.push_back(Sphere(X_FrameRoot, F(4).translation(), 0.03, kDark, false));
          break;
        case 5: {  // upper arm, along the shoulder-yaw axis down to the elbow
          const Eigen::Vector3d top = F(4).translation();
          const Eigen::Vector3d elbow = top + arm.link(5).d * F(4).linear().col(2);
          b.shapes.push_back(Between(ShapeKind::kCapsule, X_FrameRoot, top, elbow,
                                     Geometry::kUpperArmRadius, config_.colour));
          b.shapes.push_back(Sphere(X_FrameRoot, F(5).translation(), 0.024, kDark));
          break;
        }
        case 6: {  // forearm, along the pronosupination axis to the wrist
          const Eigen::Vector3d elbow = F(6).translation();
          const Eigen::Vector3d wrist = elbow + arm.link(7).d * F(6).linear().col(2);
          b.shapes.push_back(Between(ShapeKind::kCapsule, X_FrameRoot, elbow, wrist,
                                     Geometry::kForearmRadius, config_.colour));
          break;
        }
        case 7:
          b.shapes.push_back(Sphere(X_FrameRoot, F(7).translation(), 0.021, kDark));
          break;
        case 8:
          b.shapes.push_back(Sphere(X_FrameRoot, F(8).translation(), 0.018, kDark, false));
          break;
        case 9: {  // hand, in the hand frame: x towards the fingers, the palm facing s·z
          b.shapes.push_back(LocalBox({-0.01, 0.0, -0.025 * s}, {0.08, 0.065, 0.03}, kHandColour));
          b.shapes.push_back(LocalBox({0.06, 0.0, -0.025 * s}, {0.06, 0.06, 0.02}, kHandColour));
          // The left hand carries the right hand's markers mirrored (same colours).
          for (std::size_t m = 0; m < config_.markers.size(); ++m) {
            const MarkerConfig& mc = config_.markers[m];
            const std::array<double, 3> p =
                side == Side::kRight ? mc.position : kinematics::MirroredHandPoint(mc.position);
            Shape marker = LocalSphere({p[0], p[1], p[2]}, mc.radius, mc.colour);
            marker.role = ShapeRole::kMarker;
            marker.index = static_cast<int>(m);
            marker.density = 300.0;
            b.shapes.push_back(marker);
          }
          break;
        }
        default:
          break;
      }
      const int body = AddBody(std::move(b));
      const int hinge = AddHinge(arm.link(j).name, body, parent, init[static_cast<std::size_t>(j)],
                                 qi[static_cast<std::size_t>(j)], arm.link(j));
      auto& hinges =
          side == Side::kRight ? model_.layout.right_arm_hinges : model_.layout.left_arm_hinges;
      hinges[static_cast<std::size_t>(j - kinematics::kFirstArmLink)] = hinge;
      parent = body;
    }
    (side == Side::kRight ? model_.layout.right_hand_body : model_.layout.left_hand_body) = parent;
  }

  void AddHead() {
    std::array<double, 6> head_board{};
    for (std::size_t i = 0; i < 6; ++i) head_board[i] = Rad(config_.head_deg[i]);
    const std::array<double, 3> torso_board{Rad(config_.torso_deg[0]), Rad(config_.torso_deg[1]),
                                            Rad(config_.torso_deg[2])};
    std::array<std::vector<Eigen::Isometry3d>, 2> ref, init;
    std::array<std::vector<double>, 2> qi;
    for (Side side : {Side::kLeft, Side::kRight}) {
      const auto e = static_cast<std::size_t>(side);
      std::array<double, 8> chain{};
      kinematics::EyeChainAngles(side, torso_board, head_board, chain);
      qi[e].assign(chain.begin(), chain.end());
      ref[e] = Frames(kin_.eye(side), std::vector<double>(8, 0.0));
      init[e] = Frames(kin_.eye(side), qi[e]);
    }
    const DhChain& left = kin_.eye(Side::kLeft);
    auto F = [&](int frame) { return ref[0][static_cast<std::size_t>(frame) + 1]; };
    const std::array<double, 4> masses{0.1, 0.1, 1.2, 0.05};
    int parent = chest_;
    for (int j = 3; j <= 6; ++j) {
      BodySpec b;
      b.name = j == 5 ? "head" : left.link(j).name;
      b.X_WorldFrame = X_WorldRoot_ * init[0][static_cast<std::size_t>(j) + 1];
      b.mass = masses[static_cast<std::size_t>(j - 3)];
      const Eigen::Isometry3d X_FrameRoot = F(j).inverse();
      if (j == 5) {
        b.shapes.push_back(
            Box(X_FrameRoot, Vec(Geometry::kHeadMin), Vec(Geometry::kHeadMax), config_.colour));
        b.shapes.push_back(Between(ShapeKind::kCylinder, X_FrameRoot, {0.01, 0, 0.2},
                                   {0.01, 0, 0.275}, 0.025, kDark));
      } else if (j == 6) {
        const Eigen::Vector3d middle =
            0.5 * (ref[0].back().translation() + ref[1].back().translation());
        b.shapes.push_back(Sphere(X_FrameRoot, middle, 0.012, kDark, false));
      } else {
        b.shapes.push_back(Sphere(X_FrameRoot, F(j).translation(), 0.02, kDark, false));
      }
      const int body = AddBody(std::move(b));
      model_.layout.head_hinges[static_cast<std::size_t>(j - 3)] =
          AddHinge(left.link(j).name, body, parent, init[0][static_cast<std::size_t>(j)],
                   qi[0][static_cast<std::size_t>(j)], left.link(j));
      parent = body;
    }
    const int tilt = parent;
    for (Side side : {Side::kLeft, Side::kRight}) {
      const auto e = static_cast<std::size_t>(side);
      const DhChain& eye = kin_.eye(side);
      BodySpec b;
      b.name = eye.link(7).name;
      b.X_WorldFrame = X_WorldRoot_ * init[e][8];
      b.mass = 0.02;
      Shape ball = LocalSphere({0, 0, 0}, 0.0125, kWhite);
      ball.role = ShapeRole::kEye;
      ball.index = static_cast<int>(e);
      ball.collides = false;
      b.shapes.push_back(ball);
      Shape pupil = LocalSphere({0, 0, 0.0085}, 0.0055, kBlack);
      pupil.role = ShapeRole::kPupil;
      pupil.index = static_cast<int>(e);
      pupil.collides = false;
      b.shapes.push_back(pupil);
      const int body = AddBody(std::move(b));
      model_.layout.eye_bodies[e] = body;
      model_.layout.eye_pan_hinges[e] =
          AddHinge(eye.link(7).name, body, tilt, init[e][7], qi[e][7], eye.link(7));
    }
  }

  const RobotConfig& config_;
  const kinematics::IcubKinematics& kin_;
  const Eigen::Isometry3d X_WorldRoot_;
  std::array<double, 3> torso_chain_{};
  RobotModel model_;
  int base_{-1};
  int chest_{-1};
};

}  // namespace

RobotModel BuildRobotModel(const RobotConfig& config, const kinematics::IcubKinematics& kin) {
  return Builder(config, kin).Build();
}

double ShapeVolume(const Shape& shape) {
  const double r = shape.size.x();
  switch (shape.kind) {
    case ShapeKind::kBox:
      return shape.size.x() * shape.size.y() * shape.size.z();
    case ShapeKind::kSphere:
      return 4.0 / 3.0 * kPi * r * r * r;
    case ShapeKind::kCylinder:
      return kPi * r * r * shape.size.y();
    case ShapeKind::kCapsule:
      return kPi * r * r * shape.size.y() + 4.0 / 3.0 * kPi * r * r * r;
  }
  return 0.0;
}

}  // namespace cubreach::sim
