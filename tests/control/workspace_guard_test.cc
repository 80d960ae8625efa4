// The workspace guard: the arm's volume is the simulator's covers (computed here from the
// simulator's own robot model, not from kinematics/body_volume), the guard refuses every
// posture whose covers touch the table or the body, and it keeps set-points and babbling poses
// out of them.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "control/babbling/sobol.h"
#include "control/safety/group_output.h"
#include "control/safety/workspace_guard.h"
#include "kinematics/body_volume.h"
#include "sim/robot_model.h"
#include "sim/scenario.h"

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;
constexpr double kDeg = std::numbers::pi / 180.0;

// Points of a shape's surface, posed by X_WorldShape: a box's corners, a sphere's or capsule's
// ends pushed out by the radius along each axis.
std::vector<Eigen::Vector3d> SurfacePoints(const sim::Shape& s,
                                           const Eigen::Isometry3d& X_WorldShape) {
  std::vector<Eigen::Vector3d> points;
  auto add_ball = [&](const Eigen::Vector3d& c, double r) {
    for (int a = 0; a < 3; ++a) {
      for (double sign : {-1.0, 1.0}) {
        points.push_back(X_WorldShape * c + sign * r * Eigen::Vector3d::Unit(a));
      }
    }
  };
  switch (s.kind) {
    case sim::ShapeKind::kBox:
      for (int i = 0; i < 8; ++i) {
        const Eigen::Vector3d corner((i & 1 ? 0.5 : -0.5) * s.size.x(),
                                     (i & 2 ? 0.5 : -0.5) * s.size.y(),
                                     (i & 4 ? 0.5 : -0.5) * s.size.z());
        points.push_back(X_WorldShape * corner);
      }
      break;
    case sim::ShapeKind::kSphere:
      add_ball(Eigen::Vector3d::Zero(), s.size.x());
      break;
    case sim::ShapeKind::kCylinder:
    case sim::ShapeKind::kCapsule:
      add_ball(Eigen::Vector3d(0, 0, -0.5 * s.size.y()), s.size.x());
      add_ball(Eigen::Vector3d(0, 0, 0.5 * s.size.y()), s.size.x());
      break;
  }
  return points;
}

// The simulator's right-arm bodies (arm links 3 … 9) and their shapes' points at posture `arm`,
// in the world: each body carries its link's DH frame (sim/robot_model.h).
struct SimArm {
  sim::RobotModel model;
  kin::IcubKinematics kin;
  SimArm() : kin(sim::ScenarioKinematics(sim::RobotConfig{})) {
    model = sim::BuildRobotModel(sim::RobotConfig{}, kin);
  }
  std::vector<Eigen::Vector3d> Points(const kin::ArmAngles& arm, bool hand_only = false,
                                      bool from_forearm = false) const {
    const kin::TorsoAngles torso{};
    std::array<double, kin::kArmChainLinks> q{};
    kin::ArmChainAngles(torso, arm, q);
    std::array<Eigen::Isometry3d, kin::kArmChainLinks + 2> frames{};
    kin.arm(kin::Side::kRight).AllFramePoses(q, frames);
    std::vector<Eigen::Vector3d> points;
    for (int j = kin::kFirstArmLink; j < kin::kArmChainLinks; ++j) {
      if (hand_only && j != kin::kArmChainLinks - 1) continue;
      if (from_forearm && j < 6) continue;
      const sim::BodySpec& body = Body(kin.arm(kin::Side::kRight).link(j).name);
      for (const sim::Shape& s : body.shapes) {
        if (!s.collides && s.role != sim::ShapeRole::kMarker) continue;
        const Eigen::Isometry3d X =
            kin.X_WorldRoot() * frames[static_cast<std::size_t>(j) + 1] * s.X_FrameShape;
        for (const auto& p : SurfacePoints(s, X)) points.push_back(p);
      }
    }
    return points;
  }
  const sim::BodySpec& Body(const std::string& name) const {
    for (const auto& b : model.bodies) {
      if (b.name == name) return b;
    }
    throw std::runtime_error("no body " + name);
  }
};

double SegmentPointDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

TEST(BodyVolume, CapsuleToBoxDistanceMatchesDenseSampling) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    kin::OrientedBox box;
    box.X_RootBox =
        Eigen::Translation3d(u(rng), u(rng), u(rng)) *
        Eigen::AngleAxisd(3.0 * u(rng), Eigen::Vector3d(u(rng), u(rng), 1.0).normalized());
    box.half_extents = Eigen::Vector3d(0.1 + 0.3 * std::fabs(u(rng)), 0.1, 0.2);
    kin::Capsule c{Eigen::Vector3d(2 * u(rng), 2 * u(rng), 2 * u(rng)),
                   Eigen::Vector3d(2 * u(rng), 2 * u(rng), 2 * u(rng)), 0.05};
    double brute = 1e9;
    const Eigen::Isometry3d X_BoxRoot = box.X_RootBox.inverse();
    for (int i = 0; i <= 20000; ++i) {
      const Eigen::Vector3d p = X_BoxRoot * (c.a + (i / 20000.0) * (c.b - c.a));
      brute = std::min(brute, (p.cwiseAbs() - box.half_extents).cwiseMax(0.0).norm());
    }
    EXPECT_NEAR(kin::Distance(c, box), std::max(0.0, brute - c.radius), 2e-4) << trial;
  }
}

TEST(BodyVolume, TheArmsCapsulesCoverTheSimulatorsArm) {
  const SimArm sim_arm;
  std::mt19937 rng(5);
  const auto joints = kin::ArmBoardJoints(kin::Side::kRight);
  for (int trial = 0; trial < 50; ++trial) {
    kin::ArmAngles arm{};
    for (int j = 0; j < kin::kArmJoints; ++j) {
      const auto& bj = joints[static_cast<std::size_t>(j)];
      arm[static_cast<std::size_t>(j)] =
          std::uniform_real_distribution<double>(bj.min_position, bj.max_position)(rng);
    }
    const kin::TorsoAngles torso{};
    const auto capsules = kin::ArmVolume(sim_arm.kin, kin::Side::kRight, torso, arm);
    // Every point of the hand's covers and markers is inside one of the hand's capsules.
    for (const Eigen::Vector3d& p_World : sim_arm.Points(arm, /*hand_only=*/true)) {
      const Eigen::Vector3d p = sim_arm.kin.X_RootWorld() * p_World;
      double inside = 1e9;
      for (std::size_t c = 0; c < capsules.size(); ++c) {
        if (kin::kArmCapsuleParts[c] != kin::ArmPart::kHand) continue;
        inside = std::min(
            inside, SegmentPointDistance(capsules[c].a, capsules[c].b, p) - capsules[c].radius);
      }
      EXPECT_LE(inside, 1e-9) << trial;
    }
  }
}

WorkspaceGuard MakeGuard(const WorkspaceGuardConfig& config = {}) {
  WorkspaceGuard guard;
  const sim::RobotConfig robot;
  kin::HeadAngles head{};
  for (std::size_t i = 0; i < head.size(); ++i) head[i] = robot.head_deg[i] * kDeg;
  guard.Configure(sim::ScenarioKinematics(robot), kin::Side::kRight, {}, head, config);
  return guard;
}

// The lowest point of the arm's covers over the table's top, and whether any point is inside
// the chest box: the simulator's shapes, against the simulator's table.
struct Touch {
  bool table{false};
  bool chest{false};
};
Touch Touches(const SimArm& sim_arm, const kin::ArmAngles& arm) {
  const sim::TableConfig table;
  Touch t;
  const kin::OrientedBox chest = kin::ChestVolume(sim_arm.kin, kin::TorsoAngles{});
  for (const Eigen::Vector3d& p : sim_arm.Points(arm)) {
    const bool over = std::fabs(p.x() - table.top_centre[0]) <= 0.5 * table.top_size[0] &&
                      std::fabs(p.y() - table.top_centre[1]) <= 0.5 * table.top_size[1];
    if (over && p.z() <= table.top_centre[2]) t.table = true;
  }
  // The upper arm is joined to the chest at the shoulder: from the forearm on.
  for (const Eigen::Vector3d& p : sim_arm.Points(arm, false, /*from_forearm=*/true)) {
    const Eigen::Vector3d p_Chest = chest.X_RootBox.inverse() * (sim_arm.kin.X_RootWorld() * p);
    if ((p_Chest.cwiseAbs() - chest.half_extents).maxCoeff() <= 0.0) t.chest = true;
  }
  return t;
}

TEST(WorkspaceGuard, RefusesEveryPostureWhoseCoversTouchTheTableOrTheChest) {
  const SimArm sim_arm;
  const WorkspaceGuard guard = MakeGuard();
  const auto joints = kin::ArmBoardJoints(kin::Side::kRight);
  std::mt19937 rng(11);
  int touching_table = 0, touching_chest = 0, safe = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    kin::ArmAngles arm{};
    for (int j = 0; j < kin::kArmJoints; ++j) {
      const auto& bj = joints[static_cast<std::size_t>(j)];
      arm[static_cast<std::size_t>(j)] =
          std::uniform_real_distribution<double>(bj.min_position, bj.max_position)(rng);
    }
    const Touch t = Touches(sim_arm, arm);
    const Clearance c = guard.Check(arm);
    touching_table += t.table ? 1 : 0;
    touching_chest += t.chest ? 1 : 0;
    safe += c.safe ? 1 : 0;
    if (t.table || t.chest) {
      EXPECT_FALSE(c.safe) << trial << ": " << Describe(c);
    }
  }
  // Both kinds of contact were tried, and the guard still lets most of the space through.
  EXPECT_GT(touching_table, 200);
  EXPECT_GT(touching_chest, 10);
  EXPECT_GT(safe, 5000);
  std::printf("table %d chest %d safe %d of 10000\n", touching_table, touching_chest, safe);
}

TEST(WorkspaceGuard, RefusesFewPosesOfTheDemosBabblingBox) {
  const WorkspaceGuard guard = MakeGuard();
  const SimArm sim_arm;
  int truly = 0;
  const std::array<double, 6> lo{-33, 37, 28, 70, 18, -35}, hi{-13, 57, 53, 90, 45, -5};
  SobolSequence sobol(6);
  int unsafe = 0;
  double tightest = 1e9;
  for (int i = 0; i < 2000; ++i) {
    std::array<double, 6> unit{};
    sobol.Next(unit);
    std::array<double, 7> arm{};
    for (std::size_t j = 0; j < 6; ++j) arm[j] = (lo[j] + unit[j] * (hi[j] - lo[j])) * kDeg;
    arm[6] = 5.0 * kDeg;
    const Clearance c = guard.Check(arm);
    unsafe += c.safe ? 0 : 1;
    truly += Touches(sim_arm, arm).table ? 1 : 0;
    tightest = std::min(tightest, c.margin_m);
  }
  std::printf("refused %d, truly touching %d of 2000; tightest margin %.1f mm\n", unsafe, truly,
              tightest * 1e3);
  // The box was chosen to keep the hand over the table, and a few of its poses still touch
  // it: those are refused (the test above), and the guard's conservatism costs few more.
  EXPECT_GT(truly, 0);
  EXPECT_LE(unsafe, 100);
}

}  // namespace
}  // namespace cubreach::control
