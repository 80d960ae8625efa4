#include "sim/world.h"

#include <cmath>
#include <cstring>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace cubreach::sim {
namespace {

using kinematics::Side;

/// Drives a group of a World directly (what the HAL backend does through its mailboxes).
class Driver {
 public:
  Driver(World* world, const std::string& group) : world_(world) {
    group_ = world->FindGroup(group);
    EXPECT_GE(group_, 0) << group;
    command_ = world->command(static_cast<std::size_t>(group_));
  }
  std::size_t n() const {
    return world_->group_info(static_cast<std::size_t>(group_)).limits.size();
  }
  const std::vector<hal::JointLimits>& limits() const {
    return world_->group_info(static_cast<std::size_t>(group_)).limits;
  }
  void Mode(hal::ControlMode mode) {
    command_.enabled = mode != hal::ControlMode::kIdle;
    command_.mode = mode;
    ++command_.mode_serial;
    Send();
  }
  void Positions(const std::vector<double>& q) {
    std::copy(q.begin(), q.end(), command_.position.begin());
    ++command_.position_serial;
    Send();
  }
  void Velocities(const std::vector<double>& v) {
    std::copy(v.begin(), v.end(), command_.velocity.begin());
    ++command_.velocity_serial;
    Send();
  }
  void ReferenceSpeed(double speed) {
    command_.reference_velocity.fill(speed);
    ++command_.reference_serial;
    Send();
  }
  GroupState State() const {
    GroupState s;
    world_->GetState(static_cast<std::size_t>(group_), &s);
    return s;
  }

 private:
  void Send() { world_->SetCommand(static_cast<std::size_t>(group_), command_); }
  World* world_;
  int group_{-1};
  GroupCommand command_;
};

std::vector<double> RandomWithin(const std::vector<hal::JointLimits>& limits, double margin,
                                 std::mt19937_64* rng) {
  std::vector<double> q;
  for (const hal::JointLimits& l : limits) {
    q.push_back(std::uniform_real_distribution<double>(l.min_position + margin,
                                                       l.max_position - margin)(*rng));
  }
  return q;
}

bool StepFor(World* world, double seconds) {
  const auto steps =
      static_cast<int>(std::lround(seconds * 1e9 / static_cast<double>(world->step_ns())));
  for (int i = 0; i < steps; ++i) {
    if (!world->Step()) return false;
  }
  return true;
}

/// No table and no ball, so that random poses cannot collide with anything.
Scenario FreeSpace() {
  Scenario s;
  s.table.enabled = false;
  s.ball.enabled = false;
  return s;
}

// The simulated hand agrees with the DH forward kinematics of the measured joint angles to
// within 0.1 mm, at rest, at random configurations; and so do the eyes.
TEST(World, HandAndEyesAgreeWithTheDhTablesAtRest) {
  World world(FreeSpace());
  Driver arm(&world, "right_arm"), head(&world, "head");
  arm.Mode(hal::ControlMode::kPosition);
  head.Mode(hal::ControlMode::kPosition);
  arm.ReferenceSpeed(1.5);
  head.ReferenceSpeed(1.5);
  std::mt19937_64 rng(42);
  double worst_p = 0.0, worst_r = 0.0;
  for (int trial = 0; trial < 8; ++trial) {
    const std::vector<double> qa = RandomWithin(arm.limits(), 0.02, &rng);
    const std::vector<double> qh = RandomWithin(head.limits(), 0.02, &rng);
    arm.Positions(qa);
    head.Positions(qh);
    ASSERT_TRUE(StepFor(&world, 3.0)) << world.failure();
    const GroupState sa = arm.State(), sh = head.State();
    EXPECT_TRUE(sa.motion_done);
    for (std::size_t j = 0; j < 7; ++j) {
      EXPECT_NEAR(sa.position[j], qa[j], 1e-5) << "arm joint " << j;
      EXPECT_LT(std::abs(sa.velocity[j]), 1e-4);  // at rest
    }
    for (std::size_t j = 0; j < 6; ++j)
      EXPECT_NEAR(sh.position[j], qh[j], 1e-5) << "head joint " << j;
    const Eigen::Isometry3d physics = world.X_WorldHandFromPhysics(Side::kRight);
    const Eigen::Isometry3d dh = world.X_WorldHandFromEncoders(Side::kRight);
    const double dp = (physics.translation() - dh.translation()).norm();
    const double dr = Eigen::AngleAxisd(physics.linear().transpose() * dh.linear()).angle();
    EXPECT_LT(dp, 1e-4) << "trial " << trial;
    EXPECT_LT(dr, 1e-4) << "trial " << trial;
    worst_p = std::max(worst_p, dp);
    worst_r = std::max(worst_r, dr);
    for (Side eye : {Side::kLeft, Side::kRight}) {
      const Eigen::Isometry3d e_phys = world.X_WorldEyeFromPhysics(eye);
      const Eigen::Isometry3d e_dh = world.X_WorldCamera(eye);
      EXPECT_LT((e_phys.translation() - e_dh.translation()).norm(), 1e-4);
      EXPECT_LT(Eigen::AngleAxisd(e_phys.linear().transpose() * e_dh.linear()).angle(), 1e-4);
    }
  }
  RecordProperty("worst_hand_position_error_m", std::to_string(worst_p));
  RecordProperty("worst_hand_rotation_error_rad", std::to_string(worst_r));
}

// The left arm is the right's mirror image in the simulator as in the kinematics: at random
// postures (the right arm held hanging aside) its hand agrees with the left DH chain.
TEST(World, TheLeftHandAgreesWithItsDhTableAtRest) {
  Scenario scenario = FreeSpace();
  scenario.robot.left_arm = true;
  scenario.robot.right_arm_deg = scenario.robot.left_arm_deg;  // hanging aside
  World world(scenario);
  Driver left(&world, "left_arm"), right(&world, "right_arm");
  left.Mode(hal::ControlMode::kPosition);
  right.Mode(hal::ControlMode::kPosition);
  const GroupState hanging = right.State();
  right.Positions(std::vector<double>(hanging.position.begin(), hanging.position.begin() + 7));
  left.ReferenceSpeed(1.5);
  std::mt19937_64 rng(43);
  for (int trial = 0; trial < 6; ++trial) {
    const std::vector<double> q = RandomWithin(left.limits(), 0.02, &rng);
    left.Positions(q);
    ASSERT_TRUE(StepFor(&world, 3.0)) << world.failure();
    const GroupState st = left.State();
    for (std::size_t j = 0; j < 7; ++j) EXPECT_NEAR(st.position[j], q[j], 1e-4) << "joint " << j;
    const Eigen::Isometry3d physics = world.X_WorldHandFromPhysics(Side::kLeft);
    const Eigen::Isometry3d dh = world.X_WorldHandFromEncoders(Side::kLeft);
    EXPECT_LT((physics.translation() - dh.translation()).norm(), 1e-4) << "trial " << trial;
    EXPECT_LT(Eigen::AngleAxisd(physics.linear().transpose() * dh.linear()).angle(), 1e-4);
  }
}

// Commands meant to break the limits: targets far outside them, velocities at full speed into
// them, direct set-points flipping between the extremes, and idle joints falling under gravity.
// The encoders must stay within the published limits at every single step.
TEST(World, JointLimitsAreNeverExceededUnderAdversarialCommands) {
  Scenario scenario;
  scenario.ball.enabled = false;  // the table stays: the hand slams into it too
  World world(scenario);
  std::vector<Driver> groups{Driver(&world, "right_arm"), Driver(&world, "head")};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> coin(0.0, 1.0);
  std::size_t checks = 0;
  double closest = 1e9;  // nearest approach to a limit [rad]
  int phase = 0;
  auto check_every_step = [&](double seconds) {
    const auto steps = static_cast<int>(std::lround(seconds * 1000));
    for (int i = 0; i < steps; ++i) {
      ASSERT_TRUE(world.Step()) << world.failure();
      for (const Driver& d : groups) {
        const GroupState s = d.State();
        for (std::size_t j = 0; j < d.n(); ++j) {
          ASSERT_GE(s.position[j], d.limits()[j].min_position)
              << "joint " << j << " at step " << i << " phase " << phase << " v " << s.velocity[j]
              << " mode " << hal::ToString(s.mode);
          ASSERT_LE(s.position[j], d.limits()[j].max_position)
              << "joint " << j << " at step " << i << " phase " << phase << " v " << s.velocity[j]
              << " mode " << hal::ToString(s.mode);
          ASSERT_EQ(s.faults[j] & hal::kFaultLimit, 0u);
          closest = std::min({closest, s.position[j] - d.limits()[j].min_position,
                              d.limits()[j].max_position - s.position[j]});
          ++checks;
        }
      }
    }
  };
  auto beyond = [&](const Driver& d) {
    std::vector<double> q;
    for (const hal::JointLimits& l : d.limits()) {
      const double span = l.max_position - l.min_position;
      q.push_back(coin(rng) < 0.5 ? l.min_position - span : l.max_position + span);
    }
    return q;
  };
  for (int round = 0; round < 4; ++round) {
    for (Driver& d : groups) {
      d.Mode(hal::ControlMode::kPosition);
      d.ReferenceSpeed(100.0);  // clipped to the maximum
      d.Positions(beyond(d));
    }
    phase = 0;
    check_every_step(0.6);
    phase = 1;
    for (Driver& d : groups) {
      d.Mode(hal::ControlMode::kVelocity);
      std::vector<double> v;
      for (const hal::JointLimits& l : d.limits())
        v.push_back((coin(rng) < 0.5 ? -10 : 10) * l.max_velocity);
      for (int k = 0; k < 8; ++k) d.Velocities(v);
    }
    for (int k = 0; k < 8; ++k) {  // keep the commands fresh (timeout 0.1 s)
      for (Driver& d : groups) {
        std::vector<double> v;
        for (const hal::JointLimits& l : d.limits())
          v.push_back((k % 2 ? -10 : 10) * l.max_velocity);
        d.Velocities(v);
      }
      check_every_step(0.09);
    }
    phase = 2;
    for (Driver& d : groups) d.Mode(hal::ControlMode::kDirect);
    for (int k = 0; k < 10; ++k) {
      for (Driver& d : groups) d.Positions(beyond(d));
      check_every_step(0.05);
    }
    phase = 3;
    for (Driver& d : groups) d.Mode(hal::ControlMode::kIdle);  // the arm falls onto its stops
    check_every_step(0.8);
  }
  EXPECT_GT(checks, 50000u);
  RecordProperty("closest_approach_to_a_limit_rad", std::to_string(closest));
  std::printf("closest approach to a limit: %.2e rad\n", closest);
}

/// Runs a scripted session from a seed: random targets in every mode, the ball in the way.
std::vector<double> ScriptedRun(std::uint64_t seed, int* steps_out) {
  Scenario s;
  World world(s);
  Driver arm(&world, "right_arm"), head(&world, "head");
  std::mt19937_64 rng(seed);
  std::vector<double> trace;
  int steps = 0;
  const hal::ControlMode modes[] = {hal::ControlMode::kPosition, hal::ControlMode::kDirect,
                                    hal::ControlMode::kVelocity};
  for (int phase = 0; phase < 6; ++phase) {
    const hal::ControlMode mode = modes[phase % 3];
    arm.Mode(mode);
    head.Mode(mode);
    if (mode == hal::ControlMode::kVelocity) {
      std::vector<double> v(7);
      for (double& x : v) x = std::uniform_real_distribution<double>(-0.5, 0.5)(rng);
      arm.Velocities(v);
    } else {
      arm.Positions(RandomWithin(arm.limits(), 0.0, &rng));
      head.Positions(RandomWithin(head.limits(), 0.0, &rng));
    }
    for (int i = 0; i < 400; ++i, ++steps) {
      if (!world.Step()) break;
      const GroupState sa = arm.State();
      trace.insert(trace.end(), sa.position.begin(), sa.position.begin() + 7);
      trace.insert(trace.end(), sa.velocity.begin(), sa.velocity.begin() + 7);
    }
    const Eigen::Vector3d ball = world.BallPosition();
    trace.insert(trace.end(), {ball.x(), ball.y(), ball.z()});
    const Eigen::Isometry3d hand = world.X_WorldHandFromPhysics(Side::kRight);
    trace.insert(trace.end(), hand.data(), hand.data() + 16);
  }
  *steps_out = steps;
  return trace;
}

TEST(World, SameScenarioAndCommandsGiveABitIdenticalTrajectory) {
  int steps_a = 0, steps_b = 0, steps_c = 0;
  const std::vector<double> a = ScriptedRun(3, &steps_a);
  const std::vector<double> b = ScriptedRun(3, &steps_b);
  const std::vector<double> c = ScriptedRun(4, &steps_c);
  ASSERT_EQ(steps_a, 2400);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  ASSERT_EQ(a.size(), c.size());
  EXPECT_NE(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(double)));  // the check can fail
}

TEST(World, WorldsSteppedInParallelThreadsGiveTheSequentialTrajectories) {
  // The CAN boards step one world in their thread while a test or tool steps another: ODE's
  // default step threading is process-wide and unlocked, and sharing it crashed (found under
  // user-mode Linux). Each world has its own; parallel runs must equal sequential ones.
  int steps = 0;
  const std::vector<double> alone_3 = ScriptedRun(3, &steps);
  const std::vector<double> alone_4 = ScriptedRun(4, &steps);
  for (int round = 0; round < 3; ++round) {
    std::vector<double> parallel_3, parallel_4;
    int steps_3 = 0, steps_4 = 0;
    std::thread other([&] { parallel_4 = ScriptedRun(4, &steps_4); });
    parallel_3 = ScriptedRun(3, &steps_3);
    other.join();
    ASSERT_EQ(parallel_3.size(), alone_3.size());
    ASSERT_EQ(parallel_4.size(), alone_4.size());
    EXPECT_EQ(0, std::memcmp(parallel_3.data(), alone_3.data(), alone_3.size() * sizeof(double)))
        << "round " << round;
    EXPECT_EQ(0, std::memcmp(parallel_4.data(), alone_4.data(), alone_4.size() * sizeof(double)))
        << "round " << round;
  }
}

TEST(World, ABlowUpStopsTheSimulationWithAClearError) {
  for (const double speed : {1e4, std::nan("")}) {
    World world(Scenario{});
    ASSERT_TRUE(world.Step());
    world.SetBodyVelocityForTest("ball", Eigen::Vector3d(speed, 0, 0));
    EXPECT_FALSE(world.Step());
    EXPECT_NE(world.failure().find("physics blew up"), std::string::npos) << world.failure();
    EXPECT_NE(world.failure().find("'ball'"), std::string::npos) << world.failure();
    const std::int64_t t = world.time_ns();
    EXPECT_FALSE(world.Step());  // it stays stopped
    EXPECT_EQ(world.time_ns(), t);
    GroupState s;
    world.GetState(static_cast<std::size_t>(world.FindGroup("right_arm")), &s);
    EXPECT_NE(s.faults[0] & hal::kFaultDevice, 0u);
  }
  World world(Scenario{});
  EXPECT_THROW(world.SetBodyVelocityForTest("nothing", Eigen::Vector3d::Zero()),
               std::invalid_argument);
}

TEST(World, TheLockedTorsoHoldsItsPose) {
  Scenario s;
  s.robot.torso_deg = {10.0, -5.0, 8.0};
  World world(s);
  const int torso = world.FindGroup("torso");
  ASSERT_GE(torso, 0);
  const GroupInfo& info = world.group_info(static_cast<std::size_t>(torso));
  EXPECT_TRUE(info.locked);
  ASSERT_EQ(info.joint_names.size(), 3u);
  EXPECT_EQ(info.joint_names[0], "torso_yaw");
  ASSERT_TRUE(StepFor(&world, 0.5));
  const std::array<double, 3> q = world.TorsoAngles();
  EXPECT_DOUBLE_EQ(q[0], 10.0 * M_PI / 180.0);
  EXPECT_DOUBLE_EQ(q[2], 8.0 * M_PI / 180.0);
  // The arm hangs off the leaning chest, as the arm chain's torso links say.
  const Eigen::Isometry3d physics = world.X_WorldHandFromPhysics(Side::kRight);
  EXPECT_LT(
      (physics.translation() - world.X_WorldHandFromEncoders(Side::kRight).translation()).norm(),
      1e-4);
}

TEST(World, AnUnlockedTorsoMovesAndStillAgreesWithTheDhTables) {
  Scenario s = FreeSpace();
  s.robot.torso_locked = false;
  World world(s);
  Driver torso(&world, "torso"), arm(&world, "right_arm");
  EXPECT_FALSE(world.group_info(static_cast<std::size_t>(world.FindGroup("torso"))).locked);
  torso.Mode(hal::ControlMode::kPosition);
  arm.Mode(hal::ControlMode::kPosition);
  torso.Positions({0.3, -0.2, 0.25});
  arm.Positions({-0.8, 0.6, 0.3, 1.2, 0.2, -0.3, 0.1});
  ASSERT_TRUE(StepFor(&world, 4.0));
  const GroupState st = torso.State();
  EXPECT_NEAR(st.position[0], 0.3, 1e-5);
  EXPECT_NEAR(st.position[2], 0.25, 1e-5);
  const Eigen::Isometry3d physics = world.X_WorldHandFromPhysics(Side::kRight);
  EXPECT_LT(
      (physics.translation() - world.X_WorldHandFromEncoders(Side::kRight).translation()).norm(),
      1e-4);
}

TEST(World, TheBallRestsOnTheTableAndFallsOntoIt) {
  Scenario s;
  s.ball.position = {0.4, 0.1, 0.59};  // on the top (z = 0.55 + r)
  World resting(s);
  ASSERT_TRUE(StepFor(&resting, 1.0));
  EXPECT_LT((resting.BallPosition() - Eigen::Vector3d(0.4, 0.1, 0.59)).norm(), 2e-3);
  s.ball.position = {0.4, 0.1, 0.75};
  World falling(s);
  ASSERT_TRUE(StepFor(&falling, 1.5));
  EXPECT_NEAR(falling.BallPosition().z(), 0.59, 2e-3);
  EXPECT_TRUE(falling.SetBallPosition({0.5, 0.2, 0.6}));
  EXPECT_LT((falling.BallPosition() - Eigen::Vector3d(0.5, 0.2, 0.6)).norm(), 1e-12);
  EXPECT_FALSE(falling.SetBallPosition({0.5, 0.2, 0.5}));  // inside the table: refused
  EXPECT_LT((falling.BallPosition() - Eigen::Vector3d(0.5, 0.2, 0.6)).norm(), 1e-12);
}

TEST(World, TheTableStopsTheHand) {
  Scenario s;
  s.ball.enabled = false;
  World world(s);
  Driver arm(&world, "right_arm");
  arm.Mode(hal::ControlMode::kPosition);
  // A pose whose forward kinematics puts the hand below the table top, over the table.
  const std::vector<double> target_deg{-40, 20, 79, 12, -26, -24, 7};
  std::vector<double> target;
  kinematics::ArmAngles arm_angles{};
  for (std::size_t i = 0; i < 7; ++i) {
    target.push_back(target_deg[i] * M_PI / 180.0);
    arm_angles[i] = target.back();
  }
  const Eigen::Vector3d free_hand =
      world.kinematics().X_WorldHand(Side::kRight, world.TorsoAngles(), arm_angles).translation();
  ASSERT_LT(free_hand.z(), 0.52);
  ASSERT_GT(free_hand.x(), 0.15 + 0.05);  // over the table (its near edge is at x = 0.15)
  arm.Positions(target);
  ASSERT_TRUE(StepFor(&world, 3.0)) << world.failure();
  const Eigen::Isometry3d hand = world.X_WorldHandFromPhysics(Side::kRight);
  EXPECT_GT(hand.translation().z(), 0.53);
  const GroupState st = arm.State();
  double worst = 0.0;
  for (std::size_t j = 0; j < 7; ++j) worst = std::max(worst, std::abs(st.position[j] - target[j]));
  EXPECT_GT(worst, 0.05);  // it did not get there
}

}  // namespace
}  // namespace cubreach::sim
