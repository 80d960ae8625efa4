// The controller's cycle on the fake HAL, with "vision" made from the exact kinematics
// (marker and ball projections at the joints of each frame's capture time, delivered 30 ms
// late at 30 Hz): mode requests and their ids, hold and babble postures, track → reach with
// the oracle and with the Broyden-only Jacobian, a reach without a model, the set-point limits,
// and no allocation inside Cycle.

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <functional>
#include <new>
#include <numbers>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "control/controller.h"
#include "control/controller_cycle.h"
#include "control/oracle_model.h"
#include "control/safety/group_output.h"
#include "hal/fake/fake_robot.h"
#include "kinematics/camera.h"
#include "kinematics/icub.h"
#include "sim/scenario.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;
constexpr double kDeg = std::numbers::pi / 180.0;

OracleModelConfig DefaultOracle() {
  const sim::Scenario scenario;
  OracleModelConfig c;
  for (int i = 0; i < 6; ++i)
    c.head[static_cast<std::size_t>(i)] =
        scenario.robot.head_deg[static_cast<std::size_t>(i)] * kDeg;
  c.intrinsics = sim::EyeIntrinsics(scenario.cameras);
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = scenario.robot.markers[static_cast<std::size_t>(m)].position;
    c.p_HandMarker[static_cast<std::size_t>(m)] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  return c;
}

// The fake robot, the controller and synthetic vision in lock-step.
class Bench {
 public:
  /// Without `workspace_guard`, postures anywhere in the fake arm's ±1.5 rad are allowed: most
  /// tests here hold postures that the iCub's covers could not take over a table.
  /// `configure` changes the controller's config last (e.g. the ball target's).
  explicit Bench(JacobianSource source = JacobianSource::kModel, bool workspace_guard = false,
                 const std::function<void(ControllerConfig*)>& configure = {})
      : robot_(Options()) {
    arm_ = robot_.fake_group("right_arm");
    head_ = robot_.fake_group("head");
    arm_->Enable();
    head_->Enable();
    const OracleModelConfig oc = DefaultOracle();
    std::vector<double> arm0{-50 * kDeg, 35 * kDeg,  30 * kDeg, 70 * kDeg,
                             -10 * kDeg, -20 * kDeg, 0.0};
    arm_->SetPositions(arm0);
    head_->SetPositions(std::vector<double>(oc.head.begin(), oc.head.end()));
    config_.jacobian = source;
    config_.workspace_guard.enabled = workspace_guard;
    config_.fixed_wrist_yaw_deg = 0.0;
    config_.arm_box_min_deg = {-70.0, 15.0, 10.0, 45.0, -35.0, -40.0};
    config_.arm_box_max_deg = {-30.0, 55.0, 55.0, 95.0, 15.0, 0.0};
    config_.gaze.sphere_centre = false;  // the synthetic "detections" are exact centres
    if (std::getenv("NO_ORIENT")) config_.ball_target.orient_palm = false;
    if (std::getenv("GAIN")) config_.servo.gain_end_per_s = std::atof(std::getenv("GAIN"));
    for (const Eigen::Vector3d& p : oc.p_HandMarker)
      config_.hand_markers_m.push_back({p.x(), p.y(), p.z()});
    if (configure) configure(&config_);
    oracle_ = std::make_unique<OracleModel>(kinematics_, oc);
    controller_ = std::make_unique<Controller>(config_, kinematics_, oc.intrinsics, arm_, head_);
    cycle_ = std::make_unique<ControllerCycle>(controller_.get(), arm_, head_);
  }

  static hal::fake::FakeRobotOptions Options() {
    hal::fake::FakeRobotOptions o;
    o.groups["right_arm"] = {7, -1.5, 1.5, 2.0, 0.015};
    o.groups["head"] = {6, -1.2, 1.2, 2.0, 0.015};
    o.cameras = false;
    return o;
  }

  Controller& controller() { return *controller_; }
  ControllerCycle& cycle() { return *cycle_; }
  OracleModel& oracle() { return *oracle_; }
  hal::fake::FakeJointGroup* arm() { return arm_; }
  const kin::IcubKinematics& kinematics() const { return kinematics_; }
  void set_ball(const Eigen::Vector3d& p_Root) {
    ball_ = p_Root;
    has_ball_ = true;
  }
  /// The synthetic vision never finds marker m (as the palm turned to the table).
  void hide_marker(int m) { hidden_marker_ = m; }
  /// Frames stamped this much later than the joints they show (a loaded machine's camera
  /// thread): while the head moves, their triangulation is wrong.
  void set_stamp_lag_ns(std::int64_t lag_ns) { stamp_lag_ns_ = lag_ns; }
  /// The next `frames` frames see the ball `px` to the right in the left eye (a hand in front
  /// of it, a window cutting it).
  void shift_ball_in_next_frames(int frames, double px) {
    shifted_ball_frames_ = frames;
    ball_shift_px_ = px;
  }

  // One 2 ms cycle; frames every 1/30 s, delivered 30 ms after capture.
  void Step() {
    const std::int64_t now = robot_.now_ns();
    if (now >= next_frame_ns_) {
      in_flight_.push_back(Render(now));
      for (auto& eye : in_flight_.back().eyes) eye.capture_ns += stamp_lag_ns_;
      next_frame_ns_ += 33'333'333;
    }
    while (!in_flight_.empty() &&
           in_flight_.front().eyes[0].capture_ns - stamp_lag_ns_ + 30'000'000 <= now) {
      controller_->detections().Write(in_flight_.front());
      in_flight_.pop_front();
    }
    test_support::CountAllocations(count_allocations_);
    cycle_->Run(now, 0.002);
    test_support::CountAllocations(false);
    robot_.Step(2'000'000);
    controller_->PollStatus(&status_);
    TelemetryRecord r;
    while (controller_->PopTelemetry(&r)) {
      ++telemetry_;
      if (r.phase == Phase::kServoing) {
        palm_target_.push_back(Eigen::Vector4d(r.target[0], r.target[1], r.target[2], r.target[3]));
        palm_estimate_.push_back(
            Eigen::Vector4d(r.estimate[0], r.estimate[1], r.estimate[2], r.estimate[3]));
      }
    }
    CheckLimits();
  }

  bool RunUntil(std::uint64_t id, double timeout_s) {
    for (double t = 0.0; t < timeout_s; t += 0.002) {
      Step();
      if (status_.done_id == id) return true;
    }
    return false;
  }

  std::uint64_t Request(ModeRequest r) {
    r.id = ++next_id_;
    EXPECT_TRUE(controller_->RequestMode(r));
    return r.id;
  }

  const ControllerStatus& status() const { return status_; }
  long telemetry() const { return telemetry_; }
  /// The palm marker's target and estimate (u_L, v_L, u_R, v_R) each servoing cycle.
  const std::vector<Eigen::Vector4d>& palm_target() const { return palm_target_; }
  const std::vector<Eigen::Vector4d>& palm_estimate() const { return palm_estimate_; }
  /// Count operator new calls inside the cycle (read, Controller::Cycle, limit, write, publish).
  void CountAllocations(bool on) { count_allocations_ = on; }
  bool limits_ok() const { return limits_ok_; }

 private:
  vision::StereoDetections Render(std::int64_t now) {
    vision::StereoDetections d;
    hal::JointState arm, head;
    arm.Resize(7);
    head.Resize(6);
    arm_->Read(&arm);
    head_->Read(&head);
    JointVector q;
    for (int i = 0; i < 6; ++i) q(i) = arm.position[static_cast<std::size_t>(i)];
    std::array<double, 6> h{};
    std::copy_n(head.position.begin(), 6, h.begin());
    // Marker images where the head is now (the controller reaches at the fixed pose).
    OracleModelConfig oc = oracle_->config();
    oc.head = h;
    OracleModel at_head(kinematics_, oc);
    FeatureVector s;
    at_head.Predict(q, &s, nullptr);
    for (int e = 0; e < 2; ++e) {
      auto& eye = d.eyes[static_cast<std::size_t>(e)];
      eye.capture_ns = now;
      eye.num_objects = 6;
      for (int m = 0; m < kNumMarkers; ++m) {
        vision::Detection& det = eye.objects[static_cast<std::size_t>(1 + m)];
        det.u_px = s(FeatureIndex(m, 2 * e));
        det.v_px = s(FeatureIndex(m, 2 * e + 1));
        det.found = m != hidden_marker_ && std::isfinite(det.u_px) &&
                    kin::InImage(oc.intrinsics, {det.u_px, det.v_px});
        det.area_px = 100;
      }
      if (has_ball_) {
        Eigen::Vector2d uv;
        const bool ok = at_head.rig().Project(ball_, e, &uv) && kin::InImage(oc.intrinsics, uv);
        vision::Detection& det = eye.objects[0];
        det.found = ok;
        det.u_px = uv.x();
        det.v_px = uv.y();
        det.semi_major_px = det.semi_minor_px = 12.0;
        det.area_px = 400;
        if (e == 0 && shifted_ball_frames_ > 0) det.u_px += ball_shift_px_;
      }
    }
    if (shifted_ball_frames_ > 0) --shifted_ball_frames_;
    return d;
  }

  void CheckLimits() {
    for (double p : arm_->last_command())
      limits_ok_ = limits_ok_ && std::abs(p) <= 1.5 - 3 * kDeg + 1e-9;
  }

  kin::IcubKinematics kinematics_;
  hal::fake::FakeRobot robot_;
  hal::fake::FakeJointGroup* arm_;
  hal::fake::FakeJointGroup* head_;
  ControllerConfig config_;
  int hidden_marker_{-1};
  std::int64_t stamp_lag_ns_{0};
  int shifted_ball_frames_{0};
  double ball_shift_px_{0.0};
  std::unique_ptr<OracleModel> oracle_;
  std::unique_ptr<Controller> controller_;
  std::unique_ptr<ControllerCycle> cycle_;
  std::deque<vision::StereoDetections> in_flight_;
  std::int64_t next_frame_ns_{0};
  ControllerStatus status_{};
  std::uint64_t next_id_{0};
  long telemetry_{0};
  std::vector<Eigen::Vector4d> palm_target_, palm_estimate_;
  bool limits_ok_{true};
  bool count_allocations_{false};
  Eigen::Vector3d ball_{0, 0, 0};
  bool has_ball_{false};
};

// A ball ~5 cm below the palm's point in a posture inside the box (reachable from above).
Eigen::Vector3d BallBelowPosture(Bench& b, const JointVector& q) {
  std::array<Eigen::Vector3d, kNumMarkers> p;
  b.oracle().MarkerPositions(q, &p);
  return p[0] - b.kinematics().X_RootWorld().linear() * Eigen::Vector3d(0, -0.5, 1).normalized() *
                    (0.04 + 0.01 + 0.009);
}

TEST(Controller, TheWorkspaceGuardStopsAHoldShortOfTheTable) {
  Bench b(JacobianSource::kModel, /*workspace_guard=*/true);
  const WorkspaceGuard& guard = b.controller().workspace_guard();
  ASSERT_TRUE(guard.enabled());
  const std::vector<double> start{-50 * kDeg, 35 * kDeg,  30 * kDeg, 70 * kDeg,
                                  -10 * kDeg, -20 * kDeg, 0.0};  // the bench's
  ASSERT_TRUE(guard.Check(start).safe) << Describe(guard.Check(start));
  // A posture whose hand is in the table: shoulder pitch and elbow down over it.
  ModeRequest hold;
  hold.mode = Mode::kHold;
  hold.has_arm_target = true;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.4, 1.4);
  bool found = false;
  for (int i = 0; i < 5000 && !found; ++i) {
    for (double& q : hold.arm_target) q = u(rng);
    hold.arm_target[6] = 0.0;
    const Clearance c = guard.Check(hold.arm_target);
    found = c.obstacle == GuardObstacle::kTable && c.distance_m == 0.0;
  }
  ASSERT_TRUE(found);
  const auto id = b.Request(hold);
  ASSERT_TRUE(b.RunUntil(id, 10.0));
  EXPECT_EQ(b.status().phase, Phase::kFailed);
  EXPECT_EQ(b.status().outcome, Outcome::kGuarded);
  EXPECT_GT(b.status().guard_stops, 0);
  EXPECT_EQ(b.status().guard_clearance.obstacle, GuardObstacle::kTable);
  // Where the arm was stopped is safe, and it stays there.
  EXPECT_TRUE(guard.Check(b.arm()->last_command()).safe)
      << Describe(guard.Check(b.arm()->last_command()));
  const std::vector<double> stopped = b.arm()->last_command();
  for (int i = 0; i < 200; ++i) b.Step();
  for (std::size_t j = 0; j < 7; ++j) EXPECT_NEAR(b.arm()->last_command()[j], stopped[j], 1e-12);
}

TEST(Controller, HoldsPosturesAndEchoesRequestIds) {
  Bench b;
  ModeRequest hold;
  hold.mode = Mode::kHold;
  hold.has_arm_target = true;
  hold.arm_target = {-40 * kDeg, 30 * kDeg, 40 * kDeg, 60 * kDeg, 0.0, -10 * kDeg, 0.0};
  const auto id = b.Request(hold);
  ASSERT_TRUE(b.RunUntil(id, 5.0));
  EXPECT_EQ(b.status().mode, Mode::kHold);
  EXPECT_EQ(b.status().phase, Phase::kSettled);
  EXPECT_EQ(b.status().request_id, id);
  for (std::size_t j = 0; j < 7; ++j)
    EXPECT_NEAR(b.status().arm[j], hold.arm_target[j], 0.5 * kDeg);
  // One telemetry record per cycle, none dropped.
  EXPECT_EQ(static_cast<std::uint64_t>(b.telemetry()), b.status().cycle);
  EXPECT_EQ(b.status().telemetry_dropped, 0u);
  // A posture beyond the limits is clamped inside them (less the margin) and still settles.
  hold.arm_target[0] = 3.0;
  const auto id2 = b.Request(hold);
  ASSERT_TRUE(b.RunUntil(id2, 5.0));
  EXPECT_NEAR(b.status().arm[0], 1.5 - 3 * kDeg, 0.5 * kDeg);
  EXPECT_NE(b.status().clamped_joints & 1u, 0u);
  EXPECT_TRUE(b.limits_ok());
  const auto idle = b.Request({});
  ASSERT_TRUE(b.RunUntil(idle, 0.1));
  EXPECT_EQ(b.status().mode, Mode::kIdle);
}

// The controller's tunable keys (those a daemon reload applies) are exactly its
// ControllerTunables, the part Retune hands to the running controller: a key marked tunable
// elsewhere in its schema would be reported as applied and never reach it.
TEST(Controller, TheTunableKeysOfItsSchemaAreThoseOfControllerTunables) {
  config::Fields<ControllerConfig> all;
  config::Schema<ControllerConfig>::Describe(&all);
  config::Fields<ControllerTunables> tunables;
  config::Schema<ControllerTunables>::Describe(&tunables);
  std::set<std::string> marked, retuned;
  for (const auto& entry : all.entries()) {
    if (entry.tunable) marked.insert(entry.key);
    EXPECT_EQ(config::IsTunableKey<ControllerConfig>(entry.key), entry.tunable) << entry.key;
  }
  for (const auto& entry : tunables.entries()) retuned.insert(entry.key);
  EXPECT_EQ(marked, retuned);
  EXPECT_FALSE(retuned.empty());
}

// Limits retuned while the arm moves (a daemon reload of `limits`) bound every set-point from
// the next cycle on: inside the new margin and no faster than the new speed limit.
TEST(Controller, RetunedLimitsBoundEverySetpointFromTheNextCycle) {
  Bench b;
  ModeRequest hold;
  hold.mode = Mode::kHold;
  hold.has_arm_target = true;
  hold.arm_target = {-40 * kDeg, 30 * kDeg, 40 * kDeg, 60 * kDeg, 0.0, -10 * kDeg, 0.0};
  const auto first = b.Request(hold);
  ASSERT_TRUE(b.RunUntil(first, 5.0));
  // A far posture, partly beyond the new margin; halfway there the limits are retuned.
  hold.arm_target = {1.45, -1.45, 1.0, -1.0, 1.45, 0.5, -1.45};
  const auto second = b.Request(hold);
  for (int i = 0; i < 50; ++i) b.Step();
  SetpointLimiterConfig tight;
  tight.position_margin_deg = 10.0;
  tight.max_velocity_deg_s = 20.0;
  b.cycle().RetuneLimits(tight, tight);
  std::vector<double> previous = b.arm()->last_command();
  double fastest = 0.0, outermost = 0.0;
  for (int i = 0; i < 4000; ++i) {  // 8 s: 20 deg/s takes 5.5 s to the new edge
    b.Step();
    const std::vector<double>& now = b.arm()->last_command();
    for (std::size_t j = 0; j < now.size(); ++j) {
      fastest = std::max(fastest, std::abs(now[j] - previous[j]) / 0.002);
      outermost = std::max(outermost, std::abs(now[j]));
    }
    previous = now;
  }
  EXPECT_LE(fastest, 20.0 * kDeg + 1e-9) << "a set-point faster than the retuned speed limit";
  EXPECT_LE(outermost, 1.5 - 10.0 * kDeg + 1e-9) << "a set-point inside the old margin only";
  EXPECT_NEAR(std::abs(b.arm()->last_command()[0]), 1.5 - 10.0 * kDeg, 1e-6)
      << "the arm still went as far as the new limits let it";
  (void)second;
}

TEST(Controller, ReachWithoutAModelFailsCleanly) {
  Bench b;
  ModeRequest reach;
  reach.mode = Mode::kReach;
  reach.has_ball = true;
  reach.p_RootBall = {-0.3, 0.1, 0.0};
  const auto id = b.Request(reach);
  ASSERT_TRUE(b.RunUntil(id, 5.0));
  EXPECT_EQ(b.status().phase, Phase::kFailed);
  EXPECT_EQ(b.status().outcome, Outcome::kNoModel);
  // No ball known to the gaze, and none given: no-ball.
  b.controller().SetModel(&b.oracle());
  ModeRequest blind;
  blind.mode = Mode::kReach;
  const auto id2 = b.Request(blind);
  ASSERT_TRUE(b.RunUntil(id2, 5.0));
  EXPECT_EQ(b.status().outcome, Outcome::kNoBall);
}

// A posture well inside the Bench's box, the goal of most reaches here.
JointVector PostureInsideTheBox() {
  JointVector q;
  q << -40 * kDeg, 30 * kDeg, 40 * kDeg, 62 * kDeg, 0.0, -15 * kDeg;
  return q;
}

// A reach to the ball at `p_Root`, given (not tracked).
ModeRequest BallReach(const Eigen::Vector3d& p_Root) {
  ModeRequest reach;
  reach.mode = Mode::kReach;
  reach.has_ball = true;
  reach.p_RootBall = {p_Root.x(), p_Root.y(), p_Root.z()};
  return reach;
}

TEST(Controller, TracksTheBallThenReachesItWithTheOracle) {
  Bench b;
  b.controller().SetModel(&b.oracle());
  const JointVector goal = PostureInsideTheBox();
  const Eigen::Vector3d ball = BallBelowPosture(b, goal);
  b.set_ball(ball);
  ModeRequest track;
  track.mode = Mode::kTrack;
  const auto id = b.Request(track);
  ASSERT_TRUE(b.RunUntil(id, 8.0));
  EXPECT_EQ(b.status().gaze, GazeStatus::kCentred);
  const Eigen::Vector3d estimate(b.status().p_RootBall[0], b.status().p_RootBall[1],
                                 b.status().p_RootBall[2]);
  EXPECT_LT((estimate - ball).norm(), 0.002);

  ModeRequest reach;
  reach.mode = Mode::kReach;  // the gaze's triangulation is the target
  b.hide_marker(0);           // the palm is located from the other markers (the rigid hand fit)
  const auto id2 = b.Request(reach);
  ASSERT_TRUE(b.RunUntil(id2, 20.0));
  EXPECT_GT(b.status().markers_located, 20);
  EXPECT_EQ(b.status().outcome, Outcome::kSucceeded)
      << ToString(b.status().outcome) << " " << ToString(b.status().servo);
  EXPECT_EQ(b.status().servo, ServoStatus::kConverged);
  EXPECT_LT(b.status().servo_error_px, 0.5);
  EXPECT_GT(b.status().frames, 10u);
  EXPECT_TRUE(b.limits_ok());

  // Cycle allocates nothing — requests applied, frames corrected, servo and gaze running.
  for (Mode mode : {Mode::kHold, Mode::kTrack, Mode::kReach, Mode::kBabble, Mode::kIdle}) {
    ModeRequest r;
    r.mode = mode;
    r.has_arm_target = mode == Mode::kBabble;
    r.arm_target = {-45 * kDeg, 35 * kDeg, 35 * kDeg, 65 * kDeg, 0.0, -10 * kDeg, 0.0};
    test_support::ResetCountedAllocations();
    b.CountAllocations(true);
    b.Request(r);
    for (int i = 0; i < 1000; ++i) b.Step();
    b.CountAllocations(false);
    EXPECT_EQ(test_support::CountedAllocations(), 0) << ToString(mode);
  }
}

// The reach's ball is the one the gaze centred on, with the head still: the frames on the head's
// way back to the fixed pose triangulate it only as well as their stamps match the encoders.
// cubreachd under load took such a frame's ball, 4 cm off, and its servo stalled at the box's
// edges short of it.
TEST(Controller, AReachAimsAtTheBallTheGazeCentredOnNotAtTheHeadsMovingFrames) {
  Bench b;
  b.controller().SetModel(&b.oracle());
  b.set_stamp_lag_ns(60'000'000);
  const JointVector goal = PostureInsideTheBox();
  const Eigen::Vector3d ball = BallBelowPosture(b, goal);
  b.set_ball(ball);
  ModeRequest track;
  track.mode = Mode::kTrack;
  ASSERT_TRUE(b.RunUntil(b.Request(track), 8.0));
  ASSERT_EQ(b.status().gaze, GazeStatus::kCentred);
  double head_away = 0.0;
  for (std::size_t j = 0; j < 6; ++j) {
    head_away = std::max(head_away, std::abs(b.status().head[j] - b.oracle().config().head[j]));
  }
  ASSERT_GT(head_away, 5 * kDeg) << "the head must move back to the fixed pose for the reach";
  // One frame puts the ball off centre: the gaze is no longer centred when the reach comes.
  b.shift_ball_in_next_frames(1, 6.0);
  for (int i = 0; i < 60 && b.status().gaze == GazeStatus::kCentred; ++i) b.Step();
  ASSERT_EQ(b.status().gaze, GazeStatus::kTracking);

  ModeRequest reach;
  reach.mode = Mode::kReach;
  const auto id = b.Request(reach);
  double worst_estimate_m = 0.0;  // what the head's moving frames made of the ball
  bool servoing = false;
  while (!servoing) {
    b.Step();
    const Eigen::Vector3d p(b.status().p_RootBall[0], b.status().p_RootBall[1],
                            b.status().p_RootBall[2]);
    worst_estimate_m = std::max(worst_estimate_m, (p - ball).norm());
    servoing = b.status().phase == Phase::kServoing;
    ASSERT_LT(b.status().time_ns, 30'000'000'000) << "no servo";
  }
  EXPECT_GT(worst_estimate_m, 0.01) << "the lagging stamps must corrupt the moving frames";
  ASSERT_TRUE(b.RunUntil(id, 20.0));
  EXPECT_EQ(b.status().outcome, Outcome::kSucceeded) << ToString(b.status().servo);
  // The palm at its point for the true ball: the palm marker at `goal` (the servo's own error
  // is against the target it took).
  JointVector q;
  for (int j = 0; j < 6; ++j) q(j) = b.status().arm[static_cast<std::size_t>(j)];
  std::array<Eigen::Vector3d, kNumMarkers> at_end, at_goal;
  b.oracle().MarkerPositions(q, &at_end);
  b.oracle().MarkerPositions(goal, &at_goal);
  const double palm_off_m = (at_end[0] - at_goal[0]).norm();
  EXPECT_LT(palm_off_m, 0.003) << "palm " << at_end[0].transpose() << ", its point "
                               << at_goal[0].transpose();
  std::printf("moving frames' ball up to %.1f mm off; the palm %.1f mm from its point\n",
              worst_estimate_m * 1e3, palm_off_m * 1e3);
}

// The palm goes to the approach's waypoint first, then in to the pre-grasp point; a waypoint
// the arm cannot reach (outside its box) is given up when the servo stalls short of it.
TEST(Controller, ABallReachPassesTheApproachsWaypointThenArrives) {
  for (const double standoff_m : {0.03, 0.4}) {
    Bench b(JacobianSource::kModel, false,
            [&](ControllerConfig* c) { c->ball_target.standoff_m = standoff_m; });
    b.controller().SetModel(&b.oracle());
    const JointVector goal = PostureInsideTheBox();
    const Eigen::Vector3d ball = BallBelowPosture(b, goal);
    const auto id = b.Request(BallReach(ball));
    ASSERT_TRUE(b.RunUntil(id, 30.0)) << standoff_m;
    EXPECT_EQ(b.status().outcome, Outcome::kSucceeded) << ToString(b.status().servo);
    const auto& target = b.palm_target();
    ASSERT_FALSE(target.empty());
    // Two targets in turn: the waypoint, then the pre-grasp point.
    std::size_t switched = 0;
    int switches = 0;
    for (std::size_t k = 1; k < target.size(); ++k) {
      if ((target[k] - target[k - 1]).norm() > 1e-9) {
        switched = k;
        ++switches;
      }
    }
    ASSERT_EQ(switches, 1) << standoff_m;
    const Eigen::Vector4d waypoint = target.front(), final_target = target.back();
    const double far_px = (waypoint - final_target).norm();
    EXPECT_GT(far_px, 5.0) << "the waypoint is not the pre-grasp point";
    // Where the palm was when the target changed: at the waypoint (within standoff_px, 3 px, of
    // it as the servo measures a 3D point's error: the raw image distance may be a hair more),
    // or, for the unreachable one, stalled short of it.
    const Eigen::Vector4d at_switch = b.palm_estimate()[switched - 1];
    const double left = (at_switch.head<2>() - waypoint.head<2>()).norm();
    const double right = (at_switch.tail<2>() - waypoint.tail<2>()).norm();
    if (standoff_m < 0.1) {
      EXPECT_LT(std::max(left, right), 3.5) << "switched " << left << ", " << right << " px away";
    } else {
      EXPECT_GT(std::max(left, right), 100.0) << "a waypoint 40 cm out is out of reach";
    }
    std::printf(
        "standoff %.2f m: waypoint %.0f px from the pre-grasp point, switched %.1f px "
        "from it after %.2f s\n",
        standoff_m, far_px, std::max(left, right), static_cast<double>(switched) * 0.002);
  }
}

TEST(Controller, TriangulatesTheMarkersEachFrameShowsInBothEyes) {
  Bench b;
  b.hide_marker(2);
  ModeRequest hold;  // a posture of the babbling box, where the eyes see the hand
  hold.mode = Mode::kHold;
  hold.has_arm_target = true;
  hold.arm_target = {-45 * kDeg, 35 * kDeg, 35 * kDeg, 65 * kDeg, 0.0, -10 * kDeg, 0.0};
  ASSERT_TRUE(b.RunUntil(b.Request(hold), 5.0));
  for (int i = 0; i < 500; ++i) b.Step();  // still, and a few frames since
  ASSERT_GT(b.status().frames, 10u);
  // Truth: the markers where the kinematics put them at the measured joints (the frames are
  // rendered from the same kinematics at the capture's joints; the arm is still).
  JointVector q;
  for (int j = 0; j < 6; ++j) q(j) = b.status().arm[static_cast<std::size_t>(j)];
  std::array<Eigen::Vector3d, kNumMarkers> truth;
  b.oracle().MarkerPositions(q, &truth);
  EXPECT_EQ(b.status().markers_seen, 0b11011u) << "marker 2 is hidden";
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = b.status().p_RootMarkers[static_cast<std::size_t>(m)];
    if (m == 2) {
      EXPECT_TRUE(std::isnan(p[0]) && std::isnan(p[1]) && std::isnan(p[2]));
      continue;
    }
    const double error =
        (Eigen::Vector3d(p[0], p[1], p[2]) - truth[static_cast<std::size_t>(m)]).norm();
    EXPECT_LT(error, 1e-4) << "marker " << m;
  }
}

TEST(Controller, AReachServoesFromWhereTheArmWasSent) {
  // The demo sends the arm into the babbling box (where the model was trained) before the servo
  // starts: the servo must not start on the way there.
  Bench b;
  b.controller().SetModel(&b.oracle());
  const JointVector goal = PostureInsideTheBox();
  const Eigen::Vector3d ball = BallBelowPosture(b, goal);
  ModeRequest reach = BallReach(ball);
  reach.has_arm_target = true;
  reach.arm_target = {-45 * kDeg, 40 * kDeg, 30 * kDeg, 75 * kDeg, 0.0, -25 * kDeg, 0.0};
  const auto id = b.Request(reach);
  bool servoing = false;
  for (int i = 0; i < 5000 && !servoing; ++i) {
    b.Step();
    servoing = b.status().phase == Phase::kServoing;
  }
  ASSERT_TRUE(servoing);
  for (std::size_t j = 0; j < 6; ++j)
    EXPECT_NEAR(b.status().arm[j], reach.arm_target[j], 0.5 * kDeg) << "joint " << j;
  ASSERT_TRUE(b.RunUntil(id, 20.0));
  EXPECT_EQ(b.status().outcome, Outcome::kSucceeded) << ToString(b.status().servo);
  EXPECT_TRUE(b.limits_ok());
}

// Broyden's estimate, like a learnt model, need not keep the palm's four features one 3D
// point's: without the stereo-point projector (ServoTarget::stereo_points) this servo stalled
// against the joint limits ~10 px from the target.
TEST(Controller, ReachesWithTheBroydenOnlyJacobian) {
  Bench b(JacobianSource::kBroyden);
  JointVector goal;
  goal << -45 * kDeg, 40 * kDeg, 25 * kDeg, 75 * kDeg, -5 * kDeg, -20 * kDeg;
  const Eigen::Vector3d ball = BallBelowPosture(b, goal);
  b.set_ball(ball);
  const auto id = b.Request(BallReach(ball));
  ASSERT_TRUE(b.RunUntil(id, 30.0));
  EXPECT_EQ(b.status().outcome, Outcome::kSucceeded)
      << ToString(b.status().servo) << " after " << b.status().servo_elapsed_s << " s, error "
      << b.status().servo_error_px << " px, " << b.status().broyden_updates << " updates, limited "
      << b.status().limited_joints;
  EXPECT_GT(b.status().broyden_updates, 10);
  EXPECT_TRUE(b.limits_ok());
}

TEST(Controller, PoseTaskReachesFiveTargetPoints) {
  Bench b;
  b.controller().SetModel(&b.oracle());
  JointVector goal;
  goal << -55 * kDeg, 25 * kDeg, 35 * kDeg, 80 * kDeg, -15 * kDeg, -25 * kDeg;
  FeatureVector s;
  b.oracle().Predict(goal, &s, nullptr);
  ModeRequest pose;
  pose.mode = Mode::kReach;
  pose.reach = ReachKind::kPose;
  for (int i = 0; i < kNumFeatures; ++i) pose.pose_features[static_cast<std::size_t>(i)] = s(i);
  const auto id = b.Request(pose);
  ASSERT_TRUE(b.RunUntil(id, 20.0));
  EXPECT_EQ(b.status().outcome, Outcome::kSucceeded);
  for (int j = 0; j < 6; ++j)
    EXPECT_NEAR(b.status().arm[static_cast<std::size_t>(j)], goal(j), 1.0 * kDeg);
}

TEST(Controller, RefusesWrongGroups) {
  hal::fake::FakeRobotOptions o;
  o.groups["right_arm"] = {6};
  o.groups["head"] = {6};
  hal::fake::FakeRobot robot(o);
  EXPECT_THROW(Controller({}, kin::IcubKinematics{}, {}, robot.fake_group("right_arm"),
                          robot.fake_group("head")),
               std::invalid_argument);
  ControllerConfig bad;
  bad.marker_objects[2] = 9;
  hal::fake::FakeRobot ok(Bench::Options());
  EXPECT_THROW(
      Controller(bad, kin::IcubKinematics{}, {}, ok.fake_group("right_arm"), ok.fake_group("head")),
      std::invalid_argument);
}

// The controller is a function of the cycle's inputs: it reads no joint group and writes none;
// what it asks comes back as commands, and a start the groups refuse fails the request.
TEST(Controller, CycleTakesItsInputsAndFillsItsCommandsWithoutTheHal) {
  hal::fake::FakeRobot robot(Bench::Options());
  hal::fake::FakeJointGroup* arm = robot.fake_group("right_arm");
  hal::fake::FakeJointGroup* head = robot.fake_group("head");
  arm->Enable();
  head->Enable();
  const ControllerConfig config;
  Controller controller(config, kin::IcubKinematics{}, {}, arm, head);
  GroupOutput arm_output, head_output;
  arm_output.Configure(arm->limits(), config.arm_limits);
  head_output.Configure(head->limits(), config.head_limits);
  hal::JointState arm_state, head_state;
  arm_state.Resize(7);
  head_state.Resize(6);
  for (std::size_t j = 0; j < 7; ++j) arm_state.position[j] = 0.1 + 0.05 * static_cast<double>(j);
  for (std::size_t j = 0; j < 6; ++j) head_state.position[j] = -0.1 * static_cast<double>(j);
  const hal::ControlMode arm_mode = arm->control_mode();
  const std::vector<double> arm_command = arm->last_command();
  const std::size_t arm_written = arm->commands_written();

  ModeRequest hold;
  hold.mode = Mode::kHold;
  hold.id = 1;
  hold.has_arm_target = true;
  hold.arm_target = {-0.4, 0.3, 0.4, 0.6, 0.0, -0.1, 0.0};
  ASSERT_TRUE(controller.RequestMode(hold));
  ControllerInputs in;
  in.now_ns = 1'000'000;
  in.dt_s = 0.002;
  in.arm = &arm_state;
  in.head = &head_state;
  in.arm_limiter = &arm_output.limiter();
  in.head_limiter = &head_output.limiter();
  ControllerCommands out;
  controller.Cycle(in, &out);
  EXPECT_TRUE(out.commanding);
  EXPECT_TRUE(out.start) << "direct mode and the limiters from the measured positions";
  for (std::size_t j = 0; j < 7; ++j) EXPECT_EQ(out.arm[j], hold.arm_target[j]) << j;
  EXPECT_EQ(arm->control_mode(), arm_mode) << "no mode switch of its own";
  EXPECT_EQ(arm->last_command(), arm_command) << "no write of its own";
  EXPECT_EQ(arm->commands_written(), arm_written);

  // The groups refused direct mode: the request fails, and nothing more is commanded.
  ControllerWrite refused;
  refused.status = hal::Status::kBusy;
  controller.Publish(refused);
  ControllerStatus status;
  ASSERT_TRUE(controller.PollStatus(&status));
  EXPECT_EQ(status.phase, Phase::kFailed);
  EXPECT_EQ(status.outcome, Outcome::kHalError);
  EXPECT_EQ(status.done_id, 1u);
  for (std::size_t j = 0; j < 7; ++j) EXPECT_EQ(status.arm[j], arm_state.position[j]) << j;
  in.now_ns += 2'000'000;
  controller.Cycle(in, &out);
  EXPECT_FALSE(out.commanding);
}

}  // namespace
}  // namespace cubreach::control
