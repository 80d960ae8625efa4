// The reaching half on the real simulator (ODE physics, EGL rendering, the vision pipeline
// with colours learnt from rendered images): the gaze centres the ball in both eyes and the
// triangulation lands within millimetres of the truth; the servo (oracle model, to test the
// servo and not the learning) reaches the ball at fixed positions; an unreachable ball is
// reported as such; the arm never crosses a joint limit.

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "apps/common/reach_session.h"
#include "control/babbling/babbler.h"
#include "kinematics/icub.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"

namespace cubreach::demo {
namespace {

namespace kin = cubreach::kinematics;
constexpr double kDeg = std::numbers::pi / 180.0;

// Sanitizer builds are several times slower: fewer positions there, same assertions.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

control::ControllerConfig ReachConfig(const sim::Scenario& scenario) {
  control::ControllerConfig c;
  for (std::size_t i = 0; i < 6; ++i) c.fixed_head_deg[i] = scenario.robot.head_deg[i];
  // The demo's set-up: the servo works in the babbling box, at the babbling's wrist yaw.
  const control::BabblingConfig babbling;
  c.fixed_wrist_yaw_deg = babbling.wrist_yaw_deg;
  c.arm_box_min_deg.assign(babbling.box_min_deg.begin(), babbling.box_min_deg.end());
  c.arm_box_max_deg.assign(babbling.box_max_deg.begin(), babbling.box_max_deg.end());
  c.ball_target.ball_radius_m = scenario.ball.radius;
  for (const auto& marker : scenario.robot.markers) c.hand_markers_m.push_back(marker.position);
  return c;
}

const std::array<double, 7> kHome{-50 * kDeg, 35 * kDeg,  30 * kDeg, 70 * kDeg,
                                  -10 * kDeg, -20 * kDeg, 0.0};

// One simulator with learnt colours, shared by the tests of this file (building it renders).
class ReachSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scenario_ = new sim::Scenario();
    sim::SimulationOptions options;
    auto simulation = std::make_shared<sim::Simulation>(*scenario_, options);
    robot_ = sim::MakeSimRobot(simulation).release();
    // The back faces the eyes over the babbling box, the palm when the wrist turns it.
    const std::vector<std::array<double, 7>> postures{
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, 28 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 60 * kDeg, 28 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, -10 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, -45 * kDeg, -25 * kDeg, 5 * kDeg}};
    colours_ = new ColourLearningResult(LearnColours(*robot_, postures));
    pipeline_ = new vision::Pipeline(colours_->database, DemoPipelineConfig(*scenario_));
    rig_ = new LockStepRig(robot_, pipeline_, ReachConfig(*scenario_));
    std::array<double, 6> head{};
    for (std::size_t i = 0; i < 6; ++i) head[i] = scenario_->robot.head_deg[i] * kDeg;
    oracle_ = new control::OracleModel(robot_->simulation().kinematics(),
                                       OracleConfig(*scenario_, head, 0.0));
    rig_->controller().SetModel(oracle_);
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete oracle_;
    delete pipeline_;
    delete colours_;
    delete robot_;
    delete scenario_;
  }

  // Whether the arm stayed inside its published limits over the last recording (truth).
  static bool WithinLimits() {
    const auto& limits = robot_->joint_group(hal::kRightArm)->limits();
    hal::JointState s;
    s.Resize(7);
    robot_->joint_group(hal::kRightArm)->Read(&s);
    for (std::size_t j = 0; j < 7; ++j) {
      if (s.position[j] < limits[j].min_position - 1e-6 ||
          s.position[j] > limits[j].max_position + 1e-6)
        return false;
    }
    return true;
  }

  static sim::Scenario* scenario_;
  static sim::SimRobot* robot_;
  static ColourLearningResult* colours_;
  static vision::Pipeline* pipeline_;
  static LockStepRig* rig_;
  static control::OracleModel* oracle_;
};
sim::Scenario* ReachSim::scenario_ = nullptr;
sim::SimRobot* ReachSim::robot_ = nullptr;
ColourLearningResult* ReachSim::colours_ = nullptr;
vision::Pipeline* ReachSim::pipeline_ = nullptr;
LockStepRig* ReachSim::rig_ = nullptr;
control::OracleModel* ReachSim::oracle_ = nullptr;

TEST_F(ReachSim, ColoursAreLearntFromTruthMasks) {
  EXPECT_EQ(colours_->database.colors().size(), 6u);
  for (int px : colours_->pixels) EXPECT_GT(px, 50);
  // The learnt pipeline finds every object in a fresh frame, near its true image.
  const auto& d = rig_->last_detections();
  (void)d;
  hal::StereoFrame frame;
  sim::GroundTruth truth;
  sim::Simulation& simulation = robot_->simulation();
  for (int i = 0;
       i < 40 && simulation.WaitFrame(frame.sequence, 0, &frame, &truth) != hal::Status::kOk; ++i) {
    robot_->Step(5'000'000);
  }
  ASSERT_GT(frame.sequence, 0u);
  vision::StereoDetections out;
  pipeline_->Detect(frame, nullptr, &out);
  for (int e = 0; e < 2; ++e) {
    const auto& ball = out.eyes[static_cast<std::size_t>(e)].objects[kBallObject];
    ASSERT_TRUE(ball.found);
    EXPECT_LT(std::hypot(ball.u_px - truth.ball.outline[static_cast<std::size_t>(e)].centre.x(),
                         ball.v_px - truth.ball.outline[static_cast<std::size_t>(e)].centre.y()),
              1.0);
  }
}

// Each ball is placed with the arm at home, as the demo does (a ball set where the hand hung
// after colour learning was knocked off the table). Balls the eyes see whole with the arm at
// home: (0.30, -0.20) was hidden by the forearm from the right eye but for a sliver, whose
// blob the gaze centred while the ball's centre stayed 16.8 px away — never "centred", rightly.
TEST_F(ReachSim, GazeCentresTheBallAndTriangulatesItWithinMillimetres) {
  const std::vector<Eigen::Vector3d> balls{
      {0.25, -0.10, 0.59}, {0.26, -0.14, 0.59}, {0.20, -0.02, 0.59}};
  const std::size_t n = kSanitized ? 1 : balls.size();
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_TRUE(PlaceBall(*rig_, kHome, 6.0, balls[i]));
    control::ModeRequest track;
    track.mode = control::Mode::kTrack;
    ASSERT_TRUE(rig_->Request(track, 8.0)) << "ball " << i;
    const auto& s = rig_->status();
    EXPECT_EQ(s.gaze, control::GazeStatus::kCentred);
    // Centred in both eyes, by ground truth.
    const sim::GroundTruth truth = robot_->simulation().Truth();
    for (int e = 0; e < 2; ++e) {
      const auto& uv = truth.ball.uv[static_cast<std::size_t>(e)];
      EXPECT_LT(std::hypot(uv.x() - 160.0, uv.y() - 120.0), 3.0) << "eye " << e;
    }
    const Eigen::Vector3d p_Root(s.p_RootBall[0], s.p_RootBall[1], s.p_RootBall[2]);
    const Eigen::Vector3d p_World = robot_->simulation().kinematics().X_WorldRoot() * p_Root;
    EXPECT_LT((p_World - truth.ball.p_World).norm(), 0.004)
        << "ball " << i << " estimate " << p_World.transpose() << " truth "
        << truth.ball.p_World.transpose();
  }
}

// With the oracle model, through the simulator's cameras and the vision pipeline.
void ExpectReaches(LockStepRig* rig, sim::SimRobot* robot, const sim::Scenario& scenario,
                   const std::vector<Eigen::Vector3d>& balls,
                   const std::function<bool()>& within_limits) {
  ReachOptions options;
  options.servo_start = BabblingBoxCentre(control::BabblingConfig{});  // as the demo does
  for (std::size_t i = 0; i < balls.size(); ++i) {
    ASSERT_TRUE(robot->simulation().world().SetBallPosition(balls[i]));
    const ReachResult r = RunReach(*rig, kHome, options, static_cast<int>(i) + 1);
    EXPECT_TRUE(r.success) << "ball " << balls[i].transpose() << ": "
                           << control::ToString(r.outcome) << " / " << control::ToString(r.servo)
                           << ", palm " << r.hand_target_distance_m * 1000 << " mm from its point";
    EXPECT_LT(r.image_error_px, 0.5);
    EXPECT_LT(r.true_image_error_px, 1.5);
    EXPECT_LT(r.ball_displacement_m, 0.005);  // the hand stopped short of the ball
    EXPECT_GT(r.hand_ball_distance_m, scenario.ball.radius);
    EXPECT_TRUE(within_limits());
  }
}

TEST_F(ReachSim, ServoReachesFixedBallPositions) {
  const std::int64_t located_before = rig_->status().markers_located;
  ExpectReaches(rig_, robot_, *scenario_, {{0.25, -0.10, 0.59}, {0.26, -0.06, 0.59}},
                [] { return WithinLimits(); });
  // Over the ball the palm faces the table: the eyes never see it, the rigid hand fit of the
  // other markers locates it.
  EXPECT_GT(rig_->status().markers_located, located_before + 50);
}

// It stopped 8 mm from its pre-grasp point with joints at the box's edges when the servo
// started from home (outside the box).
TEST_F(ReachSim, ServoReachesANearbyBallPosition) {
  ExpectReaches(rig_, robot_, *scenario_, {{0.23, -0.08, 0.59}}, [] { return WithinLimits(); });
}

TEST_F(ReachSim, UnreachableBallIsReportedAndLimitsHold) {
  // Far out on the table: beyond the arm's reach inside the babbling box.
  ASSERT_TRUE(robot_->simulation().world().SetBallPosition({0.62, 0.25, 0.59}));
  ReachOptions options;
  options.reach_timeout_s = 12.0;
  options.attempts = 2;  // a stalled servo is tried again, and gives up again
  const Eigen::Vector3d p_Root =
      robot_->simulation().kinematics().X_RootWorld() * Eigen::Vector3d(0.62, 0.25, 0.59);
  // Predicted first (the default): refused with the reason before the arm moves.
  ASSERT_TRUE(GoHome(*rig_, kHome, options.home_timeout_s));
  const sim::GroundTruth before = robot_->simulation().Truth();
  const ReachResult refused = RunReach(*rig_, kHome, options, 9, &p_Root);
  EXPECT_FALSE(refused.success);
  EXPECT_THAT(refused.refused, ::testing::HasSubstr("unreachable: the model's servo stalls"));
  ASSERT_TRUE(refused.prediction.has_value());
  EXPECT_FALSE(refused.prediction->reachable);
  EXPECT_EQ(refused.attempts, 0);
  EXPECT_EQ(refused.steps, 0);
  EXPECT_TRUE(refused.telemetry.empty());
  const sim::GroundTruth after = robot_->simulation().Truth();
  EXPECT_LT((after.markers[0].p_World - before.markers[0].p_World).norm(), 0.005)
      << "the hand stayed where it waited";
  // Not predicted: the servo chases it, stalls at the box's edges, and the limits hold.
  options.predict = false;
  const ReachResult r = RunReach(*rig_, kHome, options, 9, &p_Root);
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(r.refused.empty());
  EXPECT_TRUE(r.servo == control::ServoStatus::kOutOfReach ||
              r.servo == control::ServoStatus::kNoProgress ||
              r.outcome == control::Outcome::kBadTarget)
      << control::ToString(r.servo);
  EXPECT_EQ(r.attempts, r.outcome == control::Outcome::kServoFailed ? 2 : 1);
  EXPECT_TRUE(WithinLimits());
  // The servo keeps to its box: a joint that starts outside it (home is out of the eyes' way,
  // outside the babbling box) only comes closer, one inside never leaves it.
  ASSERT_FALSE(r.telemetry.empty());
  const auto& start = r.telemetry.front().arm_command;
  for (const auto& t : r.telemetry) {
    for (std::size_t j = 0; j < 6; ++j) {
      const double lo = std::min(rig_->controller().arm_box_min()(static_cast<int>(j)), start[j]);
      const double hi = std::max(rig_->controller().arm_box_max()(static_cast<int>(j)), start[j]);
      ASSERT_GE(t.arm_command[j], lo - 1e-9) << "joint " << j;
      ASSERT_LE(t.arm_command[j], hi + 1e-9) << "joint " << j;
    }
  }
  ASSERT_TRUE(robot_->simulation().world().SetBallPosition({0.25, -0.10, 0.59}));
}

}  // namespace
}  // namespace cubreach::demo
