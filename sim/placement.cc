#include "sim/placement.h"

#include <fmt/format.h>

#include "sim/environment.h"
#include "sim/ode_util.h"
#include "sim/robot_model.h"

namespace cubreach::sim {

namespace {

constexpr double kTolerance = 1e-3;  // [m] touching is fine, overlapping by more is not

struct Solid {
  dGeomID geom;
  std::string what;  // "the table", "the robot's r_elbow", "objects[1] ('cup')"
  std::string key;   // for the robot's own parts: the pose key that put it there
};

std::string Position(const std::array<double, 3>& p) {
  return fmt::format("({:.3f}, {:.3f}, {:.3f})", p[0], p[1], p[2]);
}

std::string RobotPartKey(const std::string& body) {
  if (body.rfind("r_", 0) == 0) return "robot.right_arm_deg";
  if (body.rfind("l_", 0) == 0 && body != "l_eye_pan") return "robot.left_arm_deg";
  if (body.rfind("torso", 0) == 0 || body == "chest") return "robot.torso_deg";
  if (body == "base") return "robot.root_position";
  return "robot.head_deg";
}

}  // namespace

std::optional<PlacementProblem> FindPlacementProblem(const Scenario& scenario) {
  ode::EnsureInitialised();
  const kinematics::IcubKinematics kin = ScenarioKinematics(scenario.robot);
  const RobotModel model = BuildRobotModel(scenario.robot, kin);
  dSpaceID space = dSimpleSpaceCreate(nullptr);
  struct SpaceGuard {
    dSpaceID s;
    ~SpaceGuard() { dSpaceDestroy(s); }
  } guard{space};

  std::vector<Solid> robot, table, objects;
  for (const BodySpec& body : model.bodies) {
    for (const Shape& shape : body.shapes) {
      if (!shape.collides || !shape.visible) continue;
      dGeomID g = ode::CreateGeom(space, shape);
      ode::SetGeomPose(g, body.X_WorldFrame * shape.X_FrameShape);
      robot.push_back({g, fmt::format("the robot's {}", body.name), RobotPartKey(body.name)});
    }
  }
  for (const Shape& shape : TableShapes(scenario.table)) {
    dGeomID g = ode::CreateGeom(space, shape);
    ode::SetGeomPose(g, shape.X_FrameShape);
    table.push_back({g, "the table", "table"});
  }
  std::vector<std::string> object_keys;
  if (scenario.ball.enabled) {
    const Shape shape = BallShape(scenario.ball);
    dGeomID g = ode::CreateGeom(space, shape);
    ode::SetGeomPose(g, shape.X_FrameShape);
    objects.push_back(
        {g, fmt::format("the ball at {}", Position(scenario.ball.position)), "ball.position"});
  }
  for (std::size_t i = 0; i < scenario.objects.size(); ++i) {
    const ObjectConfig& o = scenario.objects[i];
    const Shape shape = ObjectShapeOf(o, static_cast<int>(i));
    dGeomID g = ode::CreateGeom(space, shape);
    ode::SetGeomPose(g, shape.X_FrameShape);
    objects.push_back({g, fmt::format("object '{}' at {}", o.name, Position(o.position)),
                       fmt::format("objects[{}].position", i)});
  }
  dGeomID floor = dCreatePlane(space, 0, 0, 1, 0);

  auto overlap = [](const Solid& a, const Solid& b) { return ode::Penetration(a.geom, b.geom); };
  // The robot must start clear of the table.
  for (const Solid& part : robot) {
    for (const Solid& t : table) {
      const double depth = overlap(part, t);
      if (depth > kTolerance) {
        return PlacementProblem{
            part.key, fmt::format("the initial pose puts {} inside the table (by {:.0f} mm)",
                                  part.what.substr(4), depth * 1e3)};
      }
    }
  }
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const Solid& o = objects[i];
    auto refuse = [&](const std::string& other, double depth) {
      return PlacementProblem{o.key, fmt::format("{} is inside {} (overlapping by {:.0f} mm); "
                                                 "move it clear",
                                                 o.what, other, depth * 1e3)};
    };
    for (const Solid& part : robot) {
      if (const double d = overlap(o, part); d > kTolerance) return refuse(part.what, d);
    }
    for (const Solid& t : table) {
      if (const double d = overlap(o, t); d > kTolerance) return refuse(t.what, d);
    }
    if (const double d = ode::Penetration(o.geom, floor); d > kTolerance) {
      return refuse("the floor", d);
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (const double d = overlap(o, objects[j]); d > kTolerance) {
        return refuse(objects[j].what, d);
      }
    }
  }
  return std::nullopt;
}

}  // namespace cubreach::sim
