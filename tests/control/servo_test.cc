// The image servo with the oracle feature model on a kinematic arm (set-points followed with
// the motors' first-order lag): it converges on fixed scenarios (palm marker to a point, all
// five markers to a pose), it reports unreachable targets, and — whatever the target and the
// gains — the joints never leave their limits. Also Broyden's update and the probe.

#include <cmath>
#include <numbers>
#include <string>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "control/oracle_model.h"
#include "control/safety/setpoint_limiter.h"
#include "control/servo/broyden.h"
#include "control/servo/image_servo.h"
#include "control/servo/reach_prediction.h"
#include "control/servo/reach_target.h"
#include "kinematics/icub.h"
#include "sim/scenario.h"

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;
using ::testing::HasSubstr;
constexpr double kDeg = std::numbers::pi / 180.0;

// The babbling box of the demo (q0 … q5) [deg].
const std::array<double, 6> kBoxMin{-70.0, 15.0, 10.0, 45.0, -35.0, -40.0};
const std::array<double, 6> kBoxMax{-30.0, 55.0, 55.0, 95.0, 15.0, 0.0};

OracleModelConfig DefaultOracle() {
  const sim::Scenario scenario;
  OracleModelConfig c;
  for (int i = 0; i < 6; ++i)
    c.head[static_cast<std::size_t>(i)] =
        scenario.robot.head_deg[static_cast<std::size_t>(i)] * kDeg;
  c.wrist_yaw = 0.0;
  c.intrinsics = sim::EyeIntrinsics(scenario.cameras);
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = scenario.robot.markers[static_cast<std::size_t>(m)].position;
    c.p_HandMarker[static_cast<std::size_t>(m)] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  return c;
}

JointVector Deg(std::array<double, 6> d) {
  JointVector q;
  for (int i = 0; i < 6; ++i) q(i) = d[static_cast<std::size_t>(i)] * kDeg;
  return q;
}

struct ServoRun {
  ServoStatus status{ServoStatus::kIdle};
  double error_px{0.0};
  double time_s{0.0};
  std::int64_t steps{0};
  JointVector q{JointVector::Zero()};
  bool limits_ok{true};
  double worst_speed{0.0};
};

// The arm: set-points through the limiter (the arm's real limits), then the motors' lag.
ServoRun RunServo(FeatureModel* model, const ServoTarget& target, const JointVector& start,
                  const ServoConfig& config, double max_time_s = 30.0) {
  const auto joints = kin::ArmBoardJoints(kin::Side::kRight);
  std::vector<hal::JointLimits> limits;
  for (const auto& j : joints) limits.push_back({j.min_position, j.max_position, 100 * kDeg});
  SetpointLimiter limiter;
  limiter.Configure(limits, {});
  JointVector lo = Deg(kBoxMin), hi = Deg(kBoxMax);
  ImageServo servo;
  servo.Configure(config, lo, hi);
  servo.Start(target);
  std::vector<double> q(7, 0.0), cmd(7, 0.0), desired(7, 0.0);
  for (int i = 0; i < 6; ++i) q[static_cast<std::size_t>(i)] = start(i);
  limiter.Reset(q);
  cmd = q;
  const double dt = 0.001;
  ServoRun run;
  ServoInput in;
  in.dt_s = dt;
  for (int step = 0; step * dt < max_time_s; ++step) {
    JointVector qm;
    for (int i = 0; i < 6; ++i) qm(i) = q[static_cast<std::size_t>(i)];
    model->Predict(qm, &in.features, &in.jacobian);
    for (int i = 0; i < 6; ++i) in.q_command(i) = cmd[static_cast<std::size_t>(i)];
    JointVector next;
    run.status = servo.Step(in, &next);
    for (int i = 0; i < 6; ++i) desired[static_cast<std::size_t>(i)] = next(i);
    const std::vector<double> before = cmd;
    limiter.Limit(desired, dt, cmd);
    for (std::size_t i = 0; i < 7; ++i) {
      run.worst_speed = std::max(run.worst_speed, std::abs(cmd[i] - before[i]) / dt);
      q[i] += (1.0 - std::exp(-dt * 60.0)) * (cmd[i] - q[i]);
      if (q[i] < joints[i].min_position || q[i] > joints[i].max_position) run.limits_ok = false;
      if (i < 6 &&
          (cmd[i] < lo(static_cast<int>(i)) - 1e-12 || cmd[i] > hi(static_cast<int>(i)) + 1e-12)) {
        run.limits_ok = false;
      }
    }
    if (run.status != ServoStatus::kRunning) break;
  }
  run.error_px = servo.max_error_px();
  run.time_s = servo.converged_s();
  run.steps = servo.converged_steps();
  for (int i = 0; i < 6; ++i) run.q(i) = q[static_cast<std::size_t>(i)];
  return run;
}

// Fixed scenarios: start and target postures inside the babbling box [deg].
struct Scenario {
  std::array<double, 6> start;
  std::array<double, 6> goal;
};
const std::array<Scenario, 5> kScenarios{{
    {{-50, 35, 30, 70, -10, -20}, {-40, 25, 45, 60, 0, -10}},
    {{-60, 20, 15, 85, -30, -35}, {-35, 50, 40, 55, 10, -5}},
    {{-35, 50, 50, 50, 10, -5}, {-65, 20, 20, 90, -25, -30}},
    {{-45, 40, 25, 75, -20, -15}, {-55, 30, 35, 65, 5, -25}},
    {{-40, 30, 35, 80, 0, -30}, {-50, 45, 15, 70, -15, -10}},
}};

TEST(ImageServo, PalmMarkerConvergesOnFixedScenarios) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  for (const auto& s : kScenarios) {
    FeatureVector goal;
    model.Predict(Deg(s.goal), &goal, nullptr);
    const ServoTarget target = ServoTarget::Point(0, goal.segment<4>(0));
    const ServoRun run = RunServo(&model, target, Deg(s.start), {});
    EXPECT_EQ(run.status, ServoStatus::kConverged) << ToString(run.status);
    EXPECT_LT(run.error_px, 0.5);
    EXPECT_GT(run.steps, 0);
    EXPECT_LT(run.time_s, 10.0);
    EXPECT_TRUE(run.limits_ok);
  }
}

TEST(ImageServo, FullPoseConvergesAndRecoversThePosture) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  for (const auto& s : kScenarios) {
    FeatureVector goal;
    model.Predict(Deg(s.goal), &goal, nullptr);
    const ServoRun run = RunServo(&model, ServoTarget::Pose(goal), Deg(s.start), {});
    EXPECT_EQ(run.status, ServoStatus::kConverged) << ToString(run.status);
    EXPECT_LT(run.error_px, 0.5);
    // Five markers in two eyes fix the hand's pose: every marker is back where it was.
    std::array<Eigen::Vector3d, kNumMarkers> reached, wanted;
    model.MarkerPositions(run.q, &reached);
    model.MarkerPositions(Deg(s.goal), &wanted);
    for (int m = 0; m < kNumMarkers; ++m) {
      EXPECT_LT((reached[static_cast<std::size_t>(m)] - wanted[static_cast<std::size_t>(m)]).norm(),
                0.003);
    }
  }
}

TEST(ImageServo, SecondaryTargetDoesNotDisturbThePrimary) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  FeatureVector goal, other;
  model.Predict(Deg(kScenarios[0].goal), &goal, nullptr);
  model.Predict(Deg(kScenarios[1].goal), &other, nullptr);
  ServoTarget target = ServoTarget::Point(0, goal.segment<4>(0));
  // An unreachable wish for the back marker (where it is in another posture).
  target.features.segment<4>(4) = other.segment<4>(4);
  target.secondary.segment<4>(4).setConstant(1.0);
  const ServoRun run = RunServo(&model, target, Deg(kScenarios[0].start), {});
  EXPECT_EQ(run.status, ServoStatus::kConverged);
  EXPECT_LT(run.error_px, 0.5);
}

TEST(ImageServo, ReportsUnreachableTargetsAndNeverCrossesLimits) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  // A posture outside the babbling box: its palm point is out of the servo's reach.
  FeatureVector far;
  model.Predict(Deg({-10, 80, 70, 20, 40, 20}), &far, nullptr);
  const ServoRun outside =
      RunServo(&model, ServoTarget::Point(0, far.segment<4>(0)), Deg(kScenarios[0].start), {});
  EXPECT_TRUE(outside.status == ServoStatus::kOutOfReach ||
              outside.status == ServoStatus::kNoProgress)
      << ToString(outside.status);
  EXPECT_TRUE(outside.limits_ok);
  // Absurd targets and gains.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> wild(-3000.0, 3000.0);
  ServoConfig reckless;
  reckless.gain_start_per_s = 500.0;
  reckless.gain_end_per_s = 1000.0;
  reckless.damping_px = 0.0;
  reckless.max_velocity_deg_s = 1000.0;
  reckless.limit_margin_deg = 0.0;
  reckless.progress_window_s = 0.5;
  reckless.timeout_s = 3.0;
  for (int trial = 0; trial < 6; ++trial) {
    ServoTarget target;
    for (int i = 0; i < kNumFeatures; ++i) target.features(i) = wild(rng);
    target.weights.setOnes();
    const ServoRun run =
        RunServo(&model, target, Deg(kScenarios[static_cast<std::size_t>(trial % 5)].start),
                 trial % 2 == 0 ? reckless : ServoConfig{}, 4.0);
    EXPECT_TRUE(run.limits_ok) << "trial " << trial;
    EXPECT_NE(run.status, ServoStatus::kConverged);
    // The limiter's speed limit held (60 deg/s by default) whatever the servo asked.
    EXPECT_LE(run.worst_speed, 60.0 * kDeg + 1e-9);
  }
}

// The rollout on the model converges where the servo does, to a posture that really reaches
// the target (checked on the model, not by the rollout's own error), and refuses a target no
// posture in the box reaches, naming the joints held at its edges.
TEST(ReachPrediction, ConvergesWhereTheServoDoesAndRefusesWhatTheBoxCannotReach) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  const JointVector lo = Deg(kBoxMin), hi = Deg(kBoxMax);
  const std::vector<std::string> names{"q0", "q1", "q2", "q3", "q4", "q5"};
  for (const Scenario& s : kScenarios) {
    FeatureVector goal;
    model.Predict(Deg(s.goal), &goal, nullptr);
    const ServoTarget target = ServoTarget::Point(0, goal.segment<4>(0));
    const ReachPrediction p = PredictReach(&model, {}, lo, hi, Deg(s.start), target);
    EXPECT_EQ(p.status, ServoStatus::kConverged);
    EXPECT_TRUE(p.reachable);
    FeatureVector at_end;
    model.Predict(p.q_final, &at_end, nullptr);
    EXPECT_LT((at_end.segment<2>(0) - goal.segment<2>(0)).norm(), ServoConfig{}.converged_px);
    EXPECT_LT((at_end.segment<2>(2) - goal.segment<2>(2)).norm(), ServoConfig{}.converged_px);
    EXPECT_TRUE(((p.q_final - lo).array() >= -1e-12).all() && ((hi - p.q_final).array() >= -1e-12).all());
    EXPECT_GE(p.motion_rad, (p.q_final - Deg(s.start)).cwiseAbs().sum() - 1e-9);
    EXPECT_GT(p.steps, 0);
    EXPECT_THAT(DescribeReachPrediction(p, names), HasSubstr("converges"));
    // The servo on the (simulated) arm converges too.
    EXPECT_EQ(RunServo(&model, target, Deg(s.start), {}).status, ServoStatus::kConverged);
  }
  FeatureVector far;
  model.Predict(Deg({-10, 80, 70, 20, 40, 20}), &far, nullptr);
  const ServoTarget outside = ServoTarget::Point(0, far.segment<4>(0));
  const ReachPrediction p = PredictReach(&model, {}, lo, hi, Deg(kScenarios[0].start), outside);
  EXPECT_FALSE(p.reachable);
  EXPECT_TRUE(p.status == ServoStatus::kOutOfReach || p.status == ServoStatus::kNoProgress)
      << ToString(p.status);
  EXPECT_GT(p.error_px, ReachPredictionOptions{}.unreachable_px);
  EXPECT_NE(p.limited_joints, 0u);
  const std::string why = DescribeReachPrediction(p, names);
  EXPECT_THAT(why, HasSubstr("stalls"));
  EXPECT_THAT(why, HasSubstr("at the edge of the model's box"));
  // A shortfall within unreachable_px is tried: the bound decides, not the status alone.
  ReachPredictionOptions lenient;
  lenient.unreachable_px = p.error_px + 1.0;
  EXPECT_TRUE(PredictReach(&model, {}, lo, hi, Deg(kScenarios[0].start), outside, lenient).reachable);
}

TEST(ImageServo, RetuneChangesTheGainsOfARunningTaskWithoutRestartingIt) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  FeatureVector goal;
  model.Predict(Deg(kScenarios[0].goal), &goal, nullptr);
  ServoConfig config;
  config.max_velocity_deg_s = 1000.0;  // no cap: the step is the gain's alone
  ImageServo kept;
  kept.Configure(config, Deg(kBoxMin), Deg(kBoxMax));
  kept.Start(ServoTarget::Point(0, goal.segment<4>(0)));
  ServoInput in;
  in.q_command = Deg(kScenarios[0].start);
  model.Predict(in.q_command, &in.features, &in.jacobian);
  JointVector next;
  for (int i = 0; i < 600; ++i)
    ASSERT_EQ(kept.Step(in, &next), ServoStatus::kRunning);  // past the ramp
  ImageServo retuned = kept;
  ServoConfig faster = config;
  faster.gain_end_per_s = 2.0 * config.gain_end_per_s;
  ImageServo::Validate(faster);
  retuned.Retune(faster);

  JointVector kept_next, retuned_next;
  ASSERT_EQ(kept.Step(in, &kept_next), ServoStatus::kRunning);
  ASSERT_EQ(retuned.Step(in, &retuned_next), ServoStatus::kRunning);
  EXPECT_EQ(retuned.steps(), kept.steps());
  EXPECT_DOUBLE_EQ(retuned.elapsed_s(), kept.elapsed_s());
  EXPECT_EQ(retuned.config().gain_end_per_s, faster.gain_end_per_s);
  const JointVector kept_step = kept_next - in.q_command;
  const JointVector retuned_step = retuned_next - in.q_command;
  ASSERT_GT(kept_step.norm(), 0.0);
  EXPECT_LT((retuned_step - 2.0 * kept_step).norm(), 1e-9 * kept_step.norm());

  ServoConfig broken = config;
  broken.gain_end_per_s = 0.0;
  EXPECT_THROW(ImageServo::Validate(broken), std::invalid_argument);
}

TEST(ImageServo, FaultsOnNonFiniteFeatures) {
  ImageServo servo;
  servo.Configure({}, JointVector::Constant(-1), JointVector::Constant(1));
  servo.Start(ServoTarget::Point(0, Eigen::Vector4d(100, 100, 90, 100)));
  ServoInput in;
  in.features.setConstant(NAN);
  JointVector next;
  EXPECT_EQ(servo.Step(in, &next), ServoStatus::kFault);
  EXPECT_EQ(next, in.q_command);
  // Uncontrolled features may be NaN (a marker behind an eye).
  servo.Start(ServoTarget::Point(1, Eigen::Vector4d(100, 100, 90, 100)));
  in.features.segment<4>(4) << 101, 100, 91, 100;
  in.jacobian.setZero();
  in.jacobian.block<4, 6>(4, 0).setOnes();
  EXPECT_EQ(servo.Step(in, &next), ServoStatus::kRunning);
}

// A ball 6 cm below the palm marker at the first scenario's goal posture.
Eigen::Vector3d BallBelowThePalm(const OracleModel& model) {
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  model.MarkerPositions(Deg(kScenarios[0].goal), &markers);
  return markers[0] + Eigen::Vector3d(0.0, 0.0, -0.06);
}

TEST(ReachTarget, PreGraspPointStandsOffTheBall) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  const Eigen::Vector3d ball = BallBelowThePalm(model);
  BallTargetConfig config;
  const Eigen::Vector3d a(0.0, 0.0, 1.0);
  const BallTarget t = MakeBallTarget(model.rig(), ball, a, config);
  ASSERT_TRUE(t.valid);
  EXPECT_NEAR((t.p_RootPalm - ball).norm(),
              config.ball_radius_m + config.clearance_m + config.marker_radius_m, 1e-12);
  EXPECT_NEAR((t.p_RootBack - t.p_RootPalm).dot(a), config.back_offset_m, 1e-12);
  StereoPoint uv;
  ASSERT_TRUE(model.rig().ProjectBoth(t.p_RootPalm, &uv));
  EXPECT_LT((t.servo.features.segment<2>(0) - uv[0]).norm(), 1e-9);
  EXPECT_EQ(t.servo.weights.sum(), 4.0);
  EXPECT_EQ(t.servo.secondary.segment<4>(4).minCoeff(), config.secondary_weight);
}

TEST(ReachTarget, TheWaypointIsThePreGraspPointFartherOutAlongTheApproach) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  const Eigen::Vector3d ball = BallBelowThePalm(model);
  BallTargetConfig config;
  config.standoff_m = 0.05;
  const Eigen::Vector3d a = Eigen::Vector3d(0.0, -0.5, 1.0).normalized();
  const BallTarget final_target = MakeBallTarget(model.rig(), ball, a, config);
  const BallTarget waypoint = MakeStandoffTarget(model.rig(), ball, a, config);
  ASSERT_TRUE(final_target.valid && waypoint.valid);
  EXPECT_LT((waypoint.p_RootPalm - (final_target.p_RootPalm + 0.05 * a)).norm(), 1e-12);
  EXPECT_LT((waypoint.p_RootBack - (final_target.p_RootBack + 0.05 * a)).norm(), 1e-12);
  StereoPoint uv;
  ASSERT_TRUE(model.rig().ProjectBoth(waypoint.p_RootPalm, &uv));
  EXPECT_LT((waypoint.servo.features.segment<2>(0) - uv[0]).norm(), 1e-9);
  EXPECT_LT((waypoint.servo.features.segment<2>(2) - uv[1]).norm(), 1e-9);
  EXPECT_GT((waypoint.servo.features - final_target.servo.features).norm(), 5.0);
}

TEST(ReachTarget, StereoPointProjectorKeepsWhatA3dPointCanDo) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  model.MarkerPositions(Deg(kScenarios[0].goal), &markers);
  const Eigen::Matrix4d P = StereoPointProjector(model.rig(), markers[0]);
  EXPECT_LT((P - P.transpose()).norm(), 1e-12);
  EXPECT_LT((P * P - P).norm(), 1e-9);
  EXPECT_NEAR(P.trace(), 3.0, 1e-9);  // rank 3
  // A small motion of the point moves its four image coordinates inside P's range.
  for (int k = 0; k < 3; ++k) {
    StereoPoint a, b;
    ASSERT_TRUE(model.rig().ProjectBoth(markers[0], &a));
    ASSERT_TRUE(model.rig().ProjectBoth(markers[0] + 1e-4 * Eigen::Vector3d::Unit(k), &b));
    Eigen::Vector4d d;
    d << b[0] - a[0], b[1] - a[1];
    EXPECT_LT((P * d - d).norm(), 1e-4 * d.norm()) << "axis " << k;  // second order left
  }
  // Behind the eyes: no projection, the identity.
  EXPECT_EQ(StereoPointProjector(model.rig(), Eigen::Vector3d(1e3, 0, 0)),
            Eigen::Matrix4d::Identity());
}

// The oracle with the palm's four outputs off one 3D point by 1 px (a learnt model's four
// networks need not agree on one point), along what no motion of the point can change.
class DisagreeingModel : public FeatureModel {
 public:
  DisagreeingModel(OracleModel* oracle, const Eigen::Vector4d& offset)
      : oracle_(oracle), offset_(offset) {}
  std::string_view name() const override { return "disagreeing"; }
  void Predict(const JointVector& q, FeatureVector* s, FeatureJacobian* J) override {
    oracle_->Predict(q, s, J);
    s->segment<4>(0) += offset_;
  }

 private:
  OracleModel* oracle_;
  Eigen::Vector4d offset_;
};

TEST(ImageServo, AStereoPointIsNotHeldUpByWhatNoMotionOfItCanRemove) {
  OracleModel oracle(kin::IcubKinematics{}, DefaultOracle());
  const Scenario& sc = kScenarios[0];
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  oracle.MarkerPositions(Deg(sc.goal), &markers);
  const Eigen::Matrix4d P = StereoPointProjector(oracle.rig(), markers[0]);
  // The unit direction P leaves out.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(P);
  const Eigen::Vector4d n = eig.eigenvectors().col(0);
  ASSERT_LT(eig.eigenvalues()(0), 1e-9);
  DisagreeingModel model(&oracle, 1.0 * n);
  FeatureVector goal;
  oracle.Predict(Deg(sc.goal), &goal, nullptr);
  ServoTarget target = ServoTarget::Point(0, goal.segment<4>(0));
  // Without the projector the 1 px can never go: the servo stalls.
  const ServoRun plain = RunServo(&model, target, Deg(sc.start), {}, 10.0);
  EXPECT_NE(plain.status, ServoStatus::kConverged) << plain.error_px << " px";
  // With it, the servo converges, and the true palm is where it should be.
  target.stereo_points = 1u;
  target.stereo_projector[0] = P;
  const ServoRun run = RunServo(&model, target, Deg(sc.start), {}, 10.0);
  EXPECT_EQ(run.status, ServoStatus::kConverged) << ToString(run.status);
  FeatureVector truth;
  oracle.Predict(run.q, &truth, nullptr);
  EXPECT_LT((truth.segment<4>(0) - goal.segment<4>(0)).norm(), 0.5);
  EXPECT_TRUE(run.limits_ok);
}

TEST(Broyden, UpdateLearnsALinearMap) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  FeatureJacobian truth;
  for (int i = 0; i < kNumFeatures; ++i) {
    for (int j = 0; j < 6; ++j) truth(i, j) = 100.0 * n(rng);
  }
  BroydenConfig config;
  config.rate = 1.0;
  config.min_step_deg = 0.01;
  BroydenModel model(config);
  const JointVector q0 = JointVector::Zero();
  const FeatureVector s0 = FeatureVector::Constant(100.0);
  model.Reset(FeatureJacobian::Zero(), q0, s0);
  FeatureMask all;
  all.fill(true);
  JointVector q = q0;
  for (int k = 0; k < 300; ++k) {
    for (int j = 0; j < 6; ++j) q(j) += 0.02 * n(rng);
    model.Observe(q, s0 + truth * (q - q0), all);
  }
  EXPECT_LT((model.jacobian() - truth).norm() / truth.norm(), 1e-6);
  FeatureVector predicted;
  const JointVector q1 = q + JointVector::Constant(0.01);
  model.Predict(q1, &predicted, nullptr);
  EXPECT_LT((predicted - (s0 + truth * (q1 - q0))).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Broyden, ProbeEstimatesTheJacobianColumnByColumn) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  BroydenConfig config;
  config.probe_step_deg = 0.5;
  JacobianProbe probe(config);
  const JointVector q0 = Deg(kScenarios[0].start);
  probe.Start(q0, Deg(kBoxMin), Deg(kBoxMax), 0.0);
  FeatureMask all;
  all.fill(true);
  double t = 0.0;
  int frames = 0;
  while (!probe.done() && frames < 100) {
    t += 0.4;
    FeatureVector s;
    model.Predict(probe.command(), &s, nullptr);  // the arm is where it was told, settled
    probe.Observe(t, t, s, all);
    ++frames;
  }
  ASSERT_TRUE(probe.done());
  EXPECT_EQ(frames, 7);
  FeatureJacobian J;
  FeatureVector s;
  model.Predict(q0, &s, &J);
  // Forward differences over 0.5 deg, walking one joint at a time: a few percent.
  EXPECT_LT((probe.jacobian() - J).norm() / J.norm(), 0.05);
}

}  // namespace
}  // namespace cubreach::control
