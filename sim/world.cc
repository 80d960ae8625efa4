#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <mutex>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "kinematics/camera.h"
#include "sim/environment.h"
#include "sim/ode_util.h"
#include "sim/placement.h"

namespace cubreach::sim {

namespace {

using kinematics::Side;
constexpr double kPi = std::numbers::pi;
double Rad(double deg) {
  return deg * kPi / 180.0;
}
constexpr int kMaxContactsPerPair = 8;

/// ODE reports internal errors (a singular matrix, a NaN quaternion…) through handlers that
/// abort by default; turn them into exceptions so that a blow-up stops the world instead.
struct OdeError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
[[noreturn]] void ThrowOdeError(int errnum, const char* msg, va_list ap) {
  std::array<char, 512> text{};
  std::vsnprintf(text.data(), text.size(), msg, ap);
  throw OdeError(fmt::format("ODE error {}: {}", errnum, text.data()));
}
void LogOdeMessage(int errnum, const char* msg, va_list ap) {
  std::array<char, 512> text{};
  std::vsnprintf(text.data(), text.size(), msg, ap);
  spdlog::debug("ODE message {}: {}", errnum, text.data());
}
void InstallOdeHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    dSetErrorHandler(&ThrowOdeError);
    dSetDebugHandler(&ThrowOdeError);
    dSetMessageHandler(&LogOdeMessage);
  });
}

enum class Owner { kRobot, kStatic, kBall, kObject };

/// Attached to every geom (dGeomSetData) to filter pairs and to find a geom's role.
struct GeomTag {
  Owner owner{Owner::kStatic};
  ShapeRole role{ShapeRole::kLink};
  int index{0};
};

}  // namespace

struct World::Impl {
  dWorldID world{nullptr};
  // ODE's default step threading is one process-wide object with no locking (Debian builds
  // ODE without ODE_EXT_mt_collisions): two worlds stepped in two threads corrupt it. Each
  // world owns its own self-threaded implementation instead.
  dThreadingImplementationID threading{nullptr};
  dSpaceID space{nullptr};
  dJointGroupID contacts{nullptr};
  dGeomID floor{nullptr};
  dGeomID ray{nullptr};

  /// A moving thing whose pose the renderer needs: a robot body, the ball, an object.
  struct Entity {
    dBodyID body{nullptr};
    Eigen::Isometry3d X_BodyFrame{Eigen::Isometry3d::Identity()};
    std::string name;
  };
  std::vector<Entity> entities;
  std::vector<int> entity_of_model_body;  // −1 for fixed bodies
  std::vector<dJointID> hinges;
  std::vector<double> hinge_initial;
  std::vector<dGeomID> geoms;  // every colliding geom
  std::vector<std::unique_ptr<GeomTag>> tags;
  std::vector<dGeomID> marker_geoms;
  dGeomID ball_geom{nullptr};
  dBodyID ball_body{nullptr};
  int ball_entity{-1};
  int board_entity{-1};              // the calibration board, a kinematic body
  std::size_t board_step{SIZE_MAX};  // the schedule's step it is at
  dContact surface{};
  // What the robot touched in this step's collisions (NearCallback), counted in Step.
  bool robot_touched_static{false};
  bool robot_touched_ball{false};
  bool robot_touched_object{false};

  ~Impl() {
    if (ray != nullptr) dGeomDestroy(ray);
    if (contacts != nullptr) dJointGroupDestroy(contacts);
    if (space != nullptr) dSpaceDestroy(space);  // destroys the geoms in it
    if (world != nullptr) dWorldDestroy(world);  // and the bodies and joints
    if (threading != nullptr) dThreadingFreeImplementation(threading);
  }

  dGeomID AddGeom(const Shape& shape, Owner owner) {
    dGeomID g = ode::CreateGeom(space, shape);
    tags.push_back(std::make_unique<GeomTag>(GeomTag{owner, shape.role, shape.index}));
    dGeomSetData(g, tags.back().get());
    geoms.push_back(g);
    return g;
  }

  /// Mass of a set of shapes with `total` kg; returns the centre of mass in their frame.
  static Eigen::Vector3d MassOf(const std::vector<Shape>& shapes, double total, dMass* mass) {
    dMassSetZero(mass);
    for (const Shape& s : shapes) {
      dMass m;
      const double r = s.size.x();
      switch (s.kind) {
        case ShapeKind::kBox:
          dMassSetBox(&m, s.density, s.size.x(), s.size.y(), s.size.z());
          break;
        case ShapeKind::kSphere:
          dMassSetSphere(&m, s.density, r);
          break;
        case ShapeKind::kCylinder:
          dMassSetCylinder(&m, s.density, 3, r, s.size.y());
          break;
        case ShapeKind::kCapsule:
          dMassSetCapsule(&m, s.density, 3, r, s.size.y());
          break;
      }
      dMatrix3 R;
      ode::ToOde(s.X_FrameShape.linear(), R);
      dMassRotate(&m, R);
      const Eigen::Vector3d t = s.X_FrameShape.translation();
      dMassTranslate(&m, t.x(), t.y(), t.z());
      dMassAdd(mass, &m);
    }
    dMassAdjust(mass, total);
    const Eigen::Vector3d c(mass->c[0], mass->c[1], mass->c[2]);
    dMassTranslate(mass, -c.x(), -c.y(), -c.z());
    return c;
  }

  /// Creates a dynamic body whose frame is at X_WorldFrame, carrying `shapes` (in the frame).
  int AddEntity(const std::string& name, const Eigen::Isometry3d& X_WorldFrame,
                const std::vector<Shape>& shapes, double total_mass, Owner owner) {
    dMass mass;
    const Eigen::Vector3d c = MassOf(shapes, total_mass, &mass);
    dBodyID body = dBodyCreate(world);
    dBodySetMass(body, &mass);
    const Eigen::Vector3d p = X_WorldFrame * c;
    dBodySetPosition(body, p.x(), p.y(), p.z());
    dMatrix3 R;
    ode::ToOde(X_WorldFrame.linear(), R);
    dBodySetRotation(body, R);
    Entity e;
    e.body = body;
    e.X_BodyFrame = Eigen::Isometry3d(Eigen::Translation3d(-c));
    e.name = name;
    for (const Shape& s : shapes) {
      if (!s.collides) continue;
      dGeomID g = AddGeom(s, owner);
      dGeomSetBody(g, body);
      const Eigen::Isometry3d X_BodyShape = e.X_BodyFrame * s.X_FrameShape;
      dMatrix3 Rs;
      ode::ToOde(X_BodyShape.linear(), Rs);
      dGeomSetOffsetPosition(g, X_BodyShape.translation().x(), X_BodyShape.translation().y(),
                             X_BodyShape.translation().z());
      dGeomSetOffsetRotation(g, Rs);
      if (s.role == ShapeRole::kMarker) marker_geoms.push_back(g);
      if (s.role == ShapeRole::kBall) ball_geom = g;
    }
    entities.push_back(e);
    return static_cast<int>(entities.size()) - 1;
  }

  void AddStatic(const Shape& s_world, Owner owner) {
    if (!s_world.collides) return;
    dGeomID g = AddGeom(s_world, owner);
    ode::SetGeomPose(g, s_world.X_FrameShape);
    if (s_world.role == ShapeRole::kBall) ball_geom = g;
  }

  static void NearCallback(void* data, dGeomID a, dGeomID b) {
    auto* self = static_cast<Impl*>(data);
    const auto* ta = static_cast<const GeomTag*>(dGeomGetData(a));
    const auto* tb = static_cast<const GeomTag*>(dGeomGetData(b));
    // No self-collisions (as iCub_SIM's default), nothing between two static geoms.
    if (ta->owner == Owner::kRobot && tb->owner == Owner::kRobot) return;
    dBodyID ba = dGeomGetBody(a), bb = dGeomGetBody(b);
    const bool dynamic_a = ba != nullptr && dBodyIsKinematic(ba) == 0;
    const bool dynamic_b = bb != nullptr && dBodyIsKinematic(bb) == 0;
    if (!dynamic_a && !dynamic_b) return;
    std::array<dContact, kMaxContactsPerPair> contacts{};
    const int n = dCollide(a, b, kMaxContactsPerPair, &contacts[0].geom, sizeof(dContact));
    if (n > 0 && (ta->owner == Owner::kRobot || tb->owner == Owner::kRobot)) {
      const Owner other = ta->owner == Owner::kRobot ? tb->owner : ta->owner;
      if (other == Owner::kStatic) self->robot_touched_static = true;
      if (other == Owner::kBall) self->robot_touched_ball = true;
      if (other == Owner::kObject) self->robot_touched_object = true;
    }
    for (int i = 0; i < n; ++i) {
      dContact& c = contacts[static_cast<std::size_t>(i)];
      c.surface = self->surface.surface;
      dJointID j = dJointCreateContact(self->world, self->contacts, &c);
      dJointAttach(j, ba, bb);
    }
  }
};

World::World(const Scenario& scenario)
    : scenario_(scenario),
      kin_(ScenarioKinematics(scenario.robot)),
      model_(BuildRobotModel(scenario.robot, kin_)),
      impl_(std::make_unique<Impl>()) {
  if (std::optional<PlacementProblem> problem = FindPlacementProblem(scenario_)) {
    throw config::ConfigError(scenario_.source, 0, 0, problem->key, problem->message);
  }
  ode::EnsureInitialised();
  InstallOdeHandlers();
  step_ns_ = std::llround(scenario_.physics.step_s * 1e9);
  const PhysicsConfig& ph = scenario_.physics;
  Impl& m = *impl_;
  m.world = dWorldCreate();
  m.threading = dThreadingAllocateSelfThreadedImplementation();
  dWorldSetStepThreadingImplementation(m.world, dThreadingImplementationGetFunctions(m.threading),
                                       m.threading);
  dWorldSetGravity(m.world, ph.gravity[0], ph.gravity[1], ph.gravity[2]);
  dWorldSetERP(m.world, ph.erp);
  dWorldSetCFM(m.world, ph.cfm);
  dWorldSetAutoDisableFlag(m.world, 0);
  // A simple space: pairs come in creation order, which keeps runs bit-identical.
  m.space = dSimpleSpaceCreate(nullptr);
  m.contacts = dJointGroupCreate(0);
  m.surface.surface.mode = dContactBounce | dContactSoftERP | dContactSoftCFM | dContactApprox1;
  m.surface.surface.mu = ph.contact_friction;
  m.surface.surface.bounce = ph.contact_bounce;
  m.surface.surface.bounce_vel = 0.05;
  m.surface.surface.soft_erp = ph.contact_erp;
  m.surface.surface.soft_cfm = ph.contact_cfm;

  scene_.floor = scenario_.floor;
  scene_.lighting = scenario_.lighting;
  scene_.cameras = scenario_.cameras;
  scene_.eye_intrinsics = EyeIntrinsics(scenario_.cameras);
  scene_.world_camera = scenario_.world_camera;

  // The robot.
  for (const BodySpec& body : model_.bodies) {
    if (body.fixed) {
      m.entity_of_model_body.push_back(-1);
      for (const Shape& s : body.shapes) {
        Shape w = s;
        w.X_FrameShape = body.X_WorldFrame * s.X_FrameShape;
        m.AddStatic(w, Owner::kRobot);
        if (w.visible) scene_.shapes.push_back({w, -1});
      }
    } else {
      const int e =
          m.AddEntity(body.name, body.X_WorldFrame, body.shapes, body.mass, Owner::kRobot);
      m.entity_of_model_body.push_back(e);
      for (const Shape& s : body.shapes) {
        if (s.visible) scene_.shapes.push_back({s, e});
      }
    }
  }
  const double margin = Rad(ph.stop_margin_deg);
  for (const HingeSpec& h : model_.hinges) {
    dJointID j = dJointCreateHinge(m.world, nullptr);
    const int child = m.entity_of_model_body.at(static_cast<std::size_t>(h.body));
    const int parent =
        h.parent < 0 ? -1 : m.entity_of_model_body.at(static_cast<std::size_t>(h.parent));
    dJointAttach(j, m.entities.at(static_cast<std::size_t>(child)).body,
                 parent < 0 ? nullptr : m.entities[static_cast<std::size_t>(parent)].body);
    dJointSetHingeAnchor(j, h.anchor_World.x(), h.anchor_World.y(), h.anchor_World.z());
    dJointSetHingeAxis(j, h.axis_World.x(), h.axis_World.y(), h.axis_World.z());
    // The stops, in ODE's angle (zero at the initial pose), a margin inside the limits.
    // The mechanical stops sit a margin inside the published limits: ODE's stops act once a
    // joint has reached them (a step late), and the margin takes up that overshoot, so the
    // encoders never read beyond the limits. The boards never drive into a stop (MotorBoard
    // approaches its range's ends asymptotically), so they matter for idle joints, collisions
    // and joints dragged by their neighbours.
    dJointSetHingeParam(j, dParamLoStop, h.min_position + margin - h.initial);
    dJointSetHingeParam(j, dParamHiStop, h.max_position - margin - h.initial);
    dJointSetHingeParam(j, dParamStopERP, 0.8);
    dJointSetHingeParam(j, dParamStopCFM, 0.0);
    dJointSetHingeParam(j, dParamBounce, 0.0);
    // At a stop ODE applies a powered motor's torque explicitly; scaled down when the motor
    // drives away from the stop, so that a joint does not jump off it.
    dJointSetHingeParam(j, dParamFudgeFactor, 0.2);
    dJointSetHingeParam(j, dParamFMax, 0.0);
    m.hinges.push_back(j);
    m.hinge_initial.push_back(h.initial);
  }

  // The environment.
  m.floor = dCreatePlane(m.space, 0, 0, 1, 0);
  m.tags.push_back(std::make_unique<GeomTag>(GeomTag{Owner::kStatic, ShapeRole::kTable, 0}));
  dGeomSetData(m.floor, m.tags.back().get());
  m.geoms.push_back(m.floor);
  for (const Shape& s : TableShapes(scenario_.table)) {
    m.AddStatic(s, Owner::kStatic);
    scene_.shapes.push_back({s, -1});
  }
  if (scenario_.ball.enabled) {
    // A body either way, so that the ball can be moved (SetBallPosition); a fixed ball is a
    // kinematic body: it pushes but is not pushed.
    const Shape ball = BallShape(scenario_.ball);
    Shape local = ball;
    local.X_FrameShape = Eigen::Isometry3d::Identity();
    m.ball_entity =
        m.AddEntity("ball", ball.X_FrameShape, {local}, scenario_.ball.mass, Owner::kBall);
    m.ball_body = m.entities.back().body;
    if (scenario_.ball.fixed) dBodySetKinematic(m.ball_body);
    scene_.shapes.push_back({local, m.ball_entity});
  }
  for (std::size_t i = 0; i < scenario_.objects.size(); ++i) {
    const ObjectConfig& o = scenario_.objects[i];
    const Shape s = ObjectShapeOf(o, static_cast<int>(i));
    if (o.fixed) {
      m.AddStatic(s, Owner::kObject);
      scene_.shapes.push_back({s, -1});
    } else {
      Shape local = s;
      local.X_FrameShape = Eigen::Isometry3d::Identity();
      const int e = m.AddEntity(o.name, s.X_FrameShape, {local}, o.mass, Owner::kObject);
      scene_.shapes.push_back({local, e});
    }
  }
  if (scenario_.calibration_board.enabled) {
    const CalibrationBoardConfig& board = scenario_.calibration_board;
    const std::vector<Shape> squares = CalibrationBoardShapes(board);
    m.board_entity = m.AddEntity("calibration_board", X_WorldBoard(board.poses.front()), squares,
                                 1.0, Owner::kObject);
    dBodySetKinematic(m.entities.back().body);
    for (const Shape& s : squares) scene_.shapes.push_back({s, m.board_entity});
  }
  scene_.num_bodies = static_cast<int>(m.entities.size());
  m.ray = dCreateRay(nullptr, 1.0);

  hinge_angle_.assign(m.hinges.size(), 0.0);
  hinge_rate_.assign(m.hinges.size(), 0.0);
  RefreshHinges();
  BuildGroups();
  UpdateStates();
}

World::~World() = default;

void World::BuildGroups() {
  const RobotLayout& L = model_.layout;
  const RobotConfig& rc = scenario_.robot;
  const double margin = Rad(scenario_.physics.stop_margin_deg);
  const kinematics::HardwareVersion arm_version = kin_.versions().arm;
  const kinematics::HardwareVersion head_version = kin_.versions().head;

  auto make = [&](const std::string& name, const std::vector<kinematics::BoardJoint>& joints,
                  const MotorConfig& motors, const std::vector<double>& initial_board) {
    GroupRuntime g;
    g.info.name = name;
    const std::size_t n = joints.size();
    for (std::size_t j = 0; j < n; ++j) {
      g.info.joint_names.push_back(joints[j].name);
      hal::JointLimits lim;
      lim.min_position = joints[j].min_position;
      lim.max_position = joints[j].max_position;
      lim.max_velocity = Rad(motors.max_velocity_deg_s.at(j));
      g.info.limits.push_back(lim);
      MotorParameters p;
      p.min_position = lim.min_position + margin;
      p.max_position = lim.max_position - margin;
      p.max_velocity = lim.max_velocity;
      p.max_acceleration = Rad(motors.max_acceleration_deg_s2);
      p.max_torque = motors.max_torque_nm.at(j);
      p.idle_friction = motors.idle_friction_nm;
      p.idle_damping = motors.idle_damping_nms;
      p.position_gain = motors.position_gain;
      p.velocity_timeout = motors.velocity_timeout_s;
      MotorBoard board(p, initial_board.at(j));
      board.SetReferenceVelocity(Rad(motors.reference_velocity_deg_s));
      g.boards.push_back(board);
    }
    return g;
  };
  auto deg = [](auto values) {
    std::vector<double> out;
    for (double v : values) out.push_back(Rad(v));
    return out;
  };
  auto identity = [](GroupRuntime* g, std::vector<int> hinges) {
    g->hinges = std::move(hinges);
    for (std::size_t j = 0; j < g->hinges.size(); ++j) {
      g->to_hinge[j][j] = 1.0;
      g->to_board[j][j] = 1.0;
    }
  };

  {
    GroupRuntime g = make("right_arm", kinematics::ArmBoardJoints(Side::kRight, arm_version),
                          rc.arm_motors, deg(rc.right_arm_deg));
    identity(&g, {L.right_arm_hinges.begin(), L.right_arm_hinges.end()});
    right_arm_group_ = static_cast<int>(groups_.size());
    groups_.push_back(std::move(g));
  }
  if (rc.left_arm) {
    GroupRuntime g = make("left_arm", kinematics::ArmBoardJoints(Side::kLeft, arm_version),
                          rc.arm_motors, deg(rc.left_arm_deg));
    identity(&g, {L.left_arm_hinges.begin(), L.left_arm_hinges.end()});
    left_arm_group_ = static_cast<int>(groups_.size());
    groups_.push_back(std::move(g));
  }
  {
    GroupRuntime g =
        make("head", kinematics::HeadBoardJoints(head_version), rc.head_motors, deg(rc.head_deg));
    identity(&g, {L.head_hinges[0], L.head_hinges[1], L.head_hinges[2], L.head_hinges[3],
                  L.eye_pan_hinges[0], L.eye_pan_hinges[1]});
    // The eyes' pans follow version ± vergence/2 (left +, right −), as the DSP couples them.
    for (std::size_t r : {4u, 5u}) g.to_hinge[r] = {};
    g.to_hinge[4][4] = 1.0;
    g.to_hinge[4][5] = 0.5;
    g.to_hinge[5][4] = 1.0;
    g.to_hinge[5][5] = -0.5;
    g.to_board[4] = {};
    g.to_board[5] = {};
    g.to_board[4][4] = 0.5;
    g.to_board[4][5] = 0.5;
    g.to_board[5][4] = 1.0;
    g.to_board[5][5] = -1.0;
    head_group_ = static_cast<int>(groups_.size());
    groups_.push_back(std::move(g));
  }
  {
    GroupRuntime g = make("torso", kinematics::TorsoBoardJoints(arm_version), rc.torso_motors,
                          deg(rc.torso_deg));
    if (rc.torso_locked) {
      g.info.locked = true;
      g.locked_position = deg(rc.torso_deg);
    } else {
      identity(&g, {L.torso_hinges[2], L.torso_hinges[1], L.torso_hinges[0]});
    }
    torso_group_ = static_cast<int>(groups_.size());
    groups_.push_back(std::move(g));
  }
  for (GroupRuntime& g : groups_) {
    g.command.reference_velocity = {};
    for (std::size_t j = 0; j < g.boards.size(); ++j) {
      g.command.reference_velocity[j] = g.boards[j].reference_velocity();
    }
    g.applied = g.command;
  }
}

int World::FindGroup(std::string_view name) const {
  for (std::size_t i = 0; i < groups_.size(); ++i) {
    if (groups_[i].info.name == name) return static_cast<int>(i);
  }
  return -1;
}

void World::SetCommand(std::size_t group, const GroupCommand& command) {
  groups_.at(group).command = command;
}

void World::GetState(std::size_t group, GroupState* state) const {
  *state = groups_.at(group).state;
}

double World::HingeAngle(int hinge) const {
  return hinge_angle_[static_cast<std::size_t>(hinge)];
}

void World::RefreshHinges() {
  // Read once per step: ODE computes each angle from the bodies' quaternions (an atan2).
  for (std::size_t h = 0; h < impl_->hinges.size(); ++h) {
    hinge_angle_[h] = impl_->hinge_initial[h] + dJointGetHingeAngle(impl_->hinges[h]);
    hinge_rate_[h] = dJointGetHingeAngleRate(impl_->hinges[h]);
  }
}

void World::ReadBoard(const GroupRuntime& g, JointArray* q, JointArray* qd) const {
  const std::size_t n = g.boards.size();
  if (g.info.locked) {
    for (std::size_t j = 0; j < n; ++j) {
      (*q)[j] = g.locked_position[j];
      if (qd != nullptr) (*qd)[j] = 0.0;
    }
    return;
  }
  std::array<double, kMaxGroupJoints> hq{}, hqd{};
  for (std::size_t h = 0; h < g.hinges.size(); ++h) {
    hq[h] = hinge_angle_[static_cast<std::size_t>(g.hinges[h])];
    hqd[h] = hinge_rate_[static_cast<std::size_t>(g.hinges[h])];
  }
  for (std::size_t j = 0; j < n; ++j) {
    double p = 0.0, v = 0.0;
    for (std::size_t h = 0; h < g.hinges.size(); ++h) {
      p += g.to_board[j][h] * hq[h];
      v += g.to_board[j][h] * hqd[h];
    }
    (*q)[j] = p;
    if (qd != nullptr) (*qd)[j] = v;
  }
}

void World::ApplyCommands() {
  const double now = static_cast<double>(time_ns_) * 1e-9;
  for (GroupRuntime& g : groups_) {
    if (g.info.locked) continue;
    const GroupCommand& c = g.command;
    GroupCommand& a = g.applied;
    const std::size_t n = g.boards.size();
    JointArray q{};
    ReadBoard(g, &q, nullptr);
    if (c.reference_serial != a.reference_serial) {
      for (std::size_t j = 0; j < n; ++j) g.boards[j].SetReferenceVelocity(c.reference_velocity[j]);
    }
    if (c.mode_serial != a.mode_serial) {
      for (std::size_t j = 0; j < n; ++j) {
        if (g.boards[j].enabled() != c.enabled) g.boards[j].SetEnabled(c.enabled, q[j]);
        g.boards[j].SetMode(c.mode, q[j]);
      }
    }
    if (c.position_serial != a.position_serial) {
      for (std::size_t j = 0; j < n; ++j) g.boards[j].SetPositionTarget(c.position[j]);
    }
    if (c.velocity_serial != a.velocity_serial) {
      for (std::size_t j = 0; j < n; ++j) g.boards[j].SetVelocityTarget(c.velocity[j], now);
    }
    a = c;
  }
}

void World::RunBoards() {
  const double dt = scenario_.physics.step_s;
  const double now = static_cast<double>(time_ns_) * 1e-9;
  for (GroupRuntime& g : groups_) {
    if (g.info.locked) continue;
    const std::size_t n = g.boards.size();
    JointArray q{};
    ReadBoard(g, &q, nullptr);
    std::array<double, kMaxGroupJoints> velocity{}, torque{}, damping{};
    for (std::size_t j = 0; j < n; ++j) {
      const MotorBoard::Output out = g.boards[j].Update(q[j], dt, now);
      velocity[j] = out.velocity;
      torque[j] = out.max_torque;
      damping[j] = out.damping;
    }
    for (std::size_t h = 0; h < g.hinges.size(); ++h) {
      double w = 0.0, f = 0.0, b = 0.0;
      for (std::size_t j = 0; j < n; ++j) {
        if (g.to_hinge[h][j] == 0.0) continue;
        w += g.to_hinge[h][j] * velocity[j];
        f = std::max(f, torque[j]);
        b = std::max(b, damping[j]);
      }
      const auto index = static_cast<std::size_t>(g.hinges[h]);
      dJointID joint = impl_->hinges[index];
      if (b > 0.0) f += b * std::abs(hinge_rate_[index]);
      dJointSetHingeParam(joint, dParamVel, w);
      dJointSetHingeParam(joint, dParamFMax, f);
    }
  }
}

void World::UpdateStates() {
  for (GroupRuntime& g : groups_) {
    GroupState& s = g.state;
    ReadBoard(g, &s.position, &s.velocity);
    s.stamp_ns = time_ns_;
    bool done = true;
    for (std::size_t j = 0; j < g.boards.size(); ++j) {
      hal::FaultMask f = hal::kNoFault;
      const hal::JointLimits& lim = g.info.limits[j];
      if (s.position[j] < lim.min_position || s.position[j] > lim.max_position) {
        f |= hal::kFaultLimit;
      }
      if (!failure_.empty()) f |= hal::kFaultDevice;
      s.faults[j] = f;
      done = done && g.boards[j].motion_done();
    }
    s.mode = g.info.locked ? hal::ControlMode::kIdle : g.boards.front().mode();
    s.enabled = !g.info.locked && g.boards.front().enabled();
    s.motion_done = done;
  }
}

bool World::CheckHealth() {
  const PhysicsConfig& ph = scenario_.physics;
  for (const Impl::Entity& e : impl_->entities) {
    const Eigen::Vector3d p = ode::FromOdeVector(dBodyGetPosition(e.body));
    const Eigen::Vector3d v = ode::FromOdeVector(dBodyGetLinearVel(e.body));
    const Eigen::Vector3d w = ode::FromOdeVector(dBodyGetAngularVel(e.body));
    std::string what;
    if (!p.allFinite() || !v.allFinite() || !w.allFinite()) {
      what = "has a non-finite position or velocity (NaN or infinity)";
    } else if (v.norm() > ph.max_linear_speed) {
      what = fmt::format("moves at {:.3g} m/s (limit physics.max_linear_speed = {} m/s)", v.norm(),
                         ph.max_linear_speed);
    } else if (w.norm() > ph.max_angular_speed) {
      what = fmt::format("spins at {:.3g} rad/s (limit physics.max_angular_speed = {} rad/s)",
                         w.norm(), ph.max_angular_speed);
    } else if (p.norm() > 1000.0) {
      what = fmt::format("is {:.3g} m from the origin", p.norm());
    }
    if (!what.empty()) {
      failure_ = fmt::format(
          "physics blew up at t = {:.3f} s (step {}): body '{}' {}; the simulation stopped "
          "(try a smaller physics.step_s or a stiffer physics.cfm/contact_cfm)",
          static_cast<double>(time_ns_) * 1e-9, steps_, e.name, what);
      return false;
    }
  }
  return true;
}

bool World::Step() {
  if (!failure_.empty()) return false;
  Impl& m = *impl_;
  // Check before ODE integrates too: it asserts (aborts) on a non-finite state.
  if (!CheckHealth()) {
    UpdateStates();
    return false;
  }
  try {
    RunCalibrationSchedule();
    ApplyCommands();
    RunBoards();
    m.robot_touched_static = m.robot_touched_ball = m.robot_touched_object = false;
    dSpaceCollide(m.space, &m, &Impl::NearCallback);
    contacts_.robot_static_steps += m.robot_touched_static ? 1 : 0;
    contacts_.robot_ball_steps += m.robot_touched_ball ? 1 : 0;
    contacts_.robot_object_steps += m.robot_touched_object ? 1 : 0;
    dWorldStep(m.world, scenario_.physics.step_s);
    dJointGroupEmpty(m.contacts);
  } catch (const OdeError& e) {
    failure_ = fmt::format("physics blew up at t = {:.3f} s (step {}): {}; the simulation stopped",
                           static_cast<double>(time_ns_) * 1e-9, steps_, e.what());
    UpdateStates();
    return false;
  }
  time_ns_ += step_ns_;
  ++steps_;
  RefreshHinges();
  const bool healthy = CheckHealth();
  UpdateStates();
  return healthy;
}

Eigen::Isometry3d World::X_WorldCalibrationBoard() const {
  const Impl& m = *impl_;
  if (m.board_entity < 0) return Eigen::Isometry3d::Identity();
  const Impl::Entity& e = m.entities[static_cast<std::size_t>(m.board_entity)];
  return ode::BodyPose(e.body) * e.X_BodyFrame;
}

void World::RunCalibrationSchedule() {
  Impl& m = *impl_;
  if (m.board_entity < 0) return;
  const CalibrationBoardConfig& board = scenario_.calibration_board;
  const auto hold_ns = std::max<std::int64_t>(1, std::llround(board.hold_s * 1e9));
  const auto step = static_cast<std::size_t>(time_ns_ / hold_ns);
  if (step == m.board_step) return;
  m.board_step = step;
  const Impl::Entity& e = m.entities[static_cast<std::size_t>(m.board_entity)];
  // CapturePose gives X_WorldBody · X_BodyFrame: the body goes where that is the board's pose.
  const Eigen::Isometry3d X_WorldBody =
      X_WorldBoard(board.poses[step % board.poses.size()]) * e.X_BodyFrame.inverse();
  dBodySetPosition(e.body, X_WorldBody.translation().x(), X_WorldBody.translation().y(),
                   X_WorldBody.translation().z());
  dMatrix3 R;
  ode::ToOde(X_WorldBody.linear(), R);
  dBodySetRotation(e.body, R);
  if (!board.head_poses_deg.empty() && head_group_ >= 0) {
    const auto& posture = board.head_poses_deg[step % board.head_poses_deg.size()];
    const auto g = static_cast<std::size_t>(head_group_);
    GroupCommand command = groups_[g].command;
    if (!command.enabled || command.mode != hal::ControlMode::kPosition) {
      command.enabled = true;
      command.mode = hal::ControlMode::kPosition;
      ++command.mode_serial;
    }
    for (std::size_t j = 0; j < posture.size(); ++j) {
      command.position[j] = posture[j] * std::numbers::pi / 180.0;
    }
    ++command.position_serial;
    SetCommand(g, command);
  }
}

void World::CapturePose(ScenePose* pose) const {
  const std::size_t n = impl_->entities.size();
  if (pose->X_WorldBody.size() != n) pose->X_WorldBody.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Impl::Entity& e = impl_->entities[i];
    pose->X_WorldBody[i] = ode::BodyPose(e.body) * e.X_BodyFrame;
  }
  pose->time_ns = time_ns_;
  pose->X_WorldCamera[0] = X_WorldCamera(Side::kLeft);
  pose->X_WorldCamera[1] = X_WorldCamera(Side::kRight);
}

std::array<double, 3> World::TorsoAngles() const {
  JointArray q{};
  ReadBoard(groups_[static_cast<std::size_t>(torso_group_)], &q, nullptr);
  return {q[0], q[1], q[2]};
}

std::array<double, 7> World::ArmAngles(Side side) const {
  const int g = side == Side::kRight ? right_arm_group_ : left_arm_group_;
  if (g < 0) throw std::logic_error("the left arm is not simulated (robot.left_arm: false)");
  JointArray q{};
  ReadBoard(groups_[static_cast<std::size_t>(g)], &q, nullptr);
  std::array<double, 7> out{};
  std::copy_n(q.begin(), 7, out.begin());
  return out;
}

std::array<double, 6> World::HeadAngles() const {
  JointArray q{};
  ReadBoard(groups_[static_cast<std::size_t>(head_group_)], &q, nullptr);
  std::array<double, 6> out{};
  std::copy_n(q.begin(), 6, out.begin());
  return out;
}

Eigen::Isometry3d World::X_WorldHandFromPhysics(Side side) const {
  const int body =
      side == Side::kRight ? model_.layout.right_hand_body : model_.layout.left_hand_body;
  if (body < 0) throw std::logic_error("the left arm is not simulated (robot.left_arm: false)");
  const Impl::Entity& e = impl_->entities[static_cast<std::size_t>(
      impl_->entity_of_model_body[static_cast<std::size_t>(body)])];
  return ode::BodyPose(e.body) * e.X_BodyFrame;
}

Eigen::Isometry3d World::X_WorldEyeFromPhysics(Side eye) const {
  const int body = model_.layout.eye_bodies[static_cast<std::size_t>(eye)];
  const Impl::Entity& e = impl_->entities[static_cast<std::size_t>(
      impl_->entity_of_model_body[static_cast<std::size_t>(body)])];
  return ode::BodyPose(e.body) * e.X_BodyFrame;
}

Eigen::Isometry3d World::X_WorldHandFromEncoders(Side side) const {
  return kin_.X_WorldHand(side, TorsoAngles(), ArmAngles(side));
}

Eigen::Isometry3d World::X_WorldCamera(Side eye) const {
  return kin_.X_WorldCamera(eye, TorsoAngles(), HeadAngles());
}

Eigen::Vector3d World::BallPosition() const {
  if (!scenario_.ball.enabled)
    return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return ode::FromOdeVector(dBodyGetPosition(impl_->ball_body));
}

bool World::SetBallPosition(const Eigen::Vector3d& p) {
  if (!scenario_.ball.enabled || !p.allFinite()) return false;
  const Eigen::Vector3d before = BallPosition();
  auto place = [&](const Eigen::Vector3d& at) {
    dBodySetPosition(impl_->ball_body, at.x(), at.y(), at.z());
    dBodySetLinearVel(impl_->ball_body, 0, 0, 0);
    dBodySetAngularVel(impl_->ball_body, 0, 0, 0);
  };
  place(p);
  for (dGeomID g : impl_->geoms) {
    if (g == impl_->ball_geom) continue;
    if (ode::Penetration(impl_->ball_geom, g) > 1e-3) {
      place(before);
      return false;
    }
  }
  return true;
}

void World::SetBodyVelocityForTest(const std::string& body, const Eigen::Vector3d& v) {
  for (const Impl::Entity& e : impl_->entities) {
    if (e.name == body) {
      dBodySetLinearVel(e.body, v.x(), v.y(), v.z());
      return;
    }
  }
  throw std::invalid_argument(fmt::format("no dynamic body '{}'", body));
}

GroundTruth World::MakeGroundTruth() const {
  GroundTruth t;
  t.intrinsics = scene_.eye_intrinsics;
  for (const MarkerConfig& mc : scenario_.robot.markers) {
    MarkerTruth m;
    m.name = mc.name;
    m.p_Hand = Eigen::Vector3d(mc.position[0], mc.position[1], mc.position[2]);
    m.radius = mc.radius;
    t.markers.push_back(m);
    if (scenario_.robot.left_arm) {
      const std::array<double, 3> p = kinematics::MirroredHandPoint(mc.position);
      m.p_Hand = Eigen::Vector3d(p[0], p[1], p[2]);
      t.left_markers.push_back(m);
    }
  }
  return t;
}

void World::ComputeGroundTruth(GroundTruth* t) const {
  const Impl& m = *impl_;
  if (t->markers.size() != scenario_.robot.markers.size()) *t = MakeGroundTruth();
  t->time_ns = time_ns_;
  t->intrinsics = scene_.eye_intrinsics;
  t->torso = TorsoAngles();
  t->right_arm = ArmAngles(Side::kRight);
  t->head = HeadAngles();
  t->X_WorldHand = X_WorldHandFromPhysics(Side::kRight);
  if (left_arm_group_ >= 0) {
    t->left_arm = ArmAngles(Side::kLeft);
    t->X_WorldLeftHand = X_WorldHandFromPhysics(Side::kLeft);
  }
  for (Side eye : {Side::kLeft, Side::kRight}) {
    t->X_WorldCamera[static_cast<std::size_t>(eye)] = kin_.X_WorldCamera(eye, t->torso, t->head);
  }
  // Is the segment from the eye to the point's near surface free of every other geom?
  auto unoccluded = [&](const Eigen::Vector3d& eye, const Eigen::Vector3d& p, double radius,
                        dGeomID self) {
    const Eigen::Vector3d d = p - eye;
    const double length = d.norm() - radius - 1e-4;
    if (length <= 0.0) return true;
    const Eigen::Vector3d u = d / d.norm();
    dGeomRaySet(m.ray, eye.x(), eye.y(), eye.z(), u.x(), u.y(), u.z());
    dGeomRaySetLength(m.ray, length);
    for (dGeomID g : m.geoms) {
      if (g == self) continue;
      dContactGeom contact;
      if (dCollide(m.ray, g, 1, &contact, sizeof(dContactGeom)) > 0) return false;
    }
    return true;
  };
  auto fill = [&](PointTruth* pt, double radius, dGeomID self) {
    for (std::size_t e = 0; e < 2; ++e) {
      const Eigen::Isometry3d& X = t->X_WorldCamera[e];
      const Eigen::Vector3d p_cam = X.inverse() * pt->p_World;
      pt->in_front[e] = kinematics::Project(t->intrinsics, p_cam, &pt->uv[e]);
      pt->in_image[e] = pt->in_front[e] && kinematics::InImage(t->intrinsics, pt->uv[e]);
      pt->unoccluded[e] = unoccluded(X.translation(), pt->p_World, radius, self);
    }
  };
  t->ball.present = scenario_.ball.enabled;
  if (t->ball.present) {
    t->ball.radius = scenario_.ball.radius;
    t->ball.p_World = BallPosition();
    fill(&t->ball, t->ball.radius, m.ball_geom);
    for (std::size_t e = 0; e < 2; ++e) {
      const Eigen::Vector3d p_cam = t->X_WorldCamera[e].inverse() * t->ball.p_World;
      t->ball.outline_valid[e] =
          kinematics::ProjectSphere(t->intrinsics, p_cam, t->ball.radius, &t->ball.outline[e]);
    }
  }
  // marker_geoms holds the right hand's markers, then the left hand's (the arms' build order).
  std::size_t geom = 0;
  for (Side side : {Side::kRight, Side::kLeft}) {
    for (MarkerTruth& mk : side == Side::kRight ? t->markers : t->left_markers) {
      mk.p_World = t->X_WorldHandOf(side) * mk.p_Hand;
      fill(&mk, mk.radius, geom < m.marker_geoms.size() ? m.marker_geoms[geom] : nullptr);
      ++geom;
    }
  }
}

}  // namespace cubreach::sim
