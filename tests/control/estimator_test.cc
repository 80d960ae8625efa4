// The feature estimator: between frames the model predicts, each frame corrects the bias at
// its capture time (joints interpolated from the history), outliers are gated.

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "control/estimator.h"
#include "control/joint_history.h"
#include "control/oracle_model.h"
#include "kinematics/icub.h"
#include "sim/scenario.h"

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

JointVector Posture(double t) {
  JointVector q;
  q << -50, 35, 30, 70, -10, -20;
  q *= kDeg;
  // A brisk motion: 20 deg amplitude at 0.5 Hz on the shoulder and elbow.
  q(0) += 20 * kDeg * std::sin(M_PI * t);
  q(3) += 15 * kDeg * std::sin(M_PI * t + 0.5);
  return q;
}

TEST(JointHistory, InterpolatesAndClamps) {
  JointHistory<2, 8> h;
  Eigen::Vector2d q;
  EXPECT_FALSE(h.At(0, &q));
  for (int i = 0; i < 20; ++i) h.Record(i * 10, Eigen::Vector2d(i, -i));
  ASSERT_TRUE(h.At(155, &q));
  EXPECT_NEAR(q.x(), 15.5, 1e-12);
  ASSERT_TRUE(h.At(0, &q));  // older than the ring holds: the oldest kept (t = 120)
  EXPECT_NEAR(q.x(), 12.0, 1e-12);
  ASSERT_TRUE(h.At(1000, &q));
  EXPECT_NEAR(q.x(), 19.0, 1e-12);
  h.Record(190, Eigen::Vector2d(7, 7));  // same stamp: replaces the newest
  ASSERT_TRUE(h.At(190, &q));
  EXPECT_NEAR(q.x(), 7.0, 1e-12);
}

// The world's features: the model's plus an offset the model does not know (a calibration
// error). Frames every 1/30 s, delivered 40 ms after capture.
double RunEstimator(bool use_capture_time, double* rejected) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  FeatureEstimator estimator;
  FeatureVector offset;
  for (int i = 0; i < kNumFeatures; ++i) offset(i) = 3.0 + 0.1 * i;
  const double dt = 0.001, latency = 0.04, period = 1.0 / 30.0;
  std::vector<FeatureMeasurement> in_flight;
  double next = 0.0, worst_late = 0.0;
  bool outlier_sent = false;
  for (int step = 0; step < 4000; ++step) {
    const double t = step * dt;
    const auto now_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
    const JointVector q = Posture(t);
    estimator.RecordJoints(now_ns, q);
    if (t >= next) {
      FeatureMeasurement m;
      m.capture_ns = now_ns;
      model.Predict(q, &m.features, nullptr);
      m.features += offset;
      m.valid.fill(true);
      if (t >= 2.0 && !outlier_sent) {
        m.features.segment<2>(0) += Eigen::Vector2d(80.0, 0.0);  // a wrong blob
        outlier_sent = true;
      }
      in_flight.push_back(m);
      next += period;
    }
    while (!in_flight.empty() &&
           static_cast<double>(now_ns - in_flight.front().capture_ns) * 1e-9 >= latency - 1e-9) {
      FeatureMeasurement m = in_flight.front();
      in_flight.erase(in_flight.begin());
      if (!use_capture_time) m.capture_ns = now_ns;  // as if it were taken on arrival
      estimator.Correct(m, now_ns, &model);
    }
    FeatureVector predicted, estimate, truth;
    model.Predict(q, &predicted, nullptr);
    estimator.Estimate(predicted, q, &estimate);
    truth = predicted + offset;
    if (t > 1.0) worst_late = std::max(worst_late, (estimate - truth).cwiseAbs().maxCoeff());
  }
  *rejected = static_cast<double>(estimator.rejected());
  return worst_late;
}

TEST(FeatureEstimator, CorrectsAtCaptureTimeAtControlRate) {
  double rejected = 0.0;
  const double with_capture_time = RunEstimator(true, &rejected);
  EXPECT_LT(with_capture_time, 0.05);  // the offset is learnt; the model carries the motion
  EXPECT_GE(rejected, 1.0);            // the wrong blob was gated
  double rejected_naive = 0.0;
  const double naive = RunEstimator(false, &rejected_naive);
  // Correcting at arrival time mixes 40 ms of motion into the bias: pixels of error.
  EXPECT_GT(naive, 10.0 * with_capture_time);
  EXPECT_GT(naive, 1.0);
}

// A frame captured at t = 1 s in which only marker 0 is seen, in the left eye, `offset` px off
// the model's prediction at q.
FeatureMeasurement OnlyMarker0Left(OracleModel& model, const JointVector& q, double offset) {
  FeatureMeasurement m;
  m.capture_ns = 1'000'000'000;
  model.Predict(q, &m.features, nullptr);
  m.features.array() += offset;
  m.valid.fill(false);
  m.valid[0] = m.valid[1] = true;
  return m;
}

TEST(FeatureEstimator, IgnoresStaleFramesAndUnseenPoints) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  FeatureEstimator estimator;
  const JointVector q = Posture(0.0);
  estimator.RecordJoints(1'000'000'000, q);
  const FeatureMeasurement m = OnlyMarker0Left(model, q, 2.0);
  EXPECT_EQ(estimator.Correct(m, 2'000'000'000, &model), 0);  // 1 s old
  EXPECT_EQ(estimator.Correct(m, 1'010'000'000, &model), 1);
  EXPECT_NEAR(estimator.bias()(0), 2.0, 1e-9);
  EXPECT_EQ(estimator.bias()(2), 0.0);  // the right eye was not seen
  EXPECT_TRUE(estimator.point_initialised(0, 0));
  EXPECT_FALSE(estimator.point_initialised(0, 1));
}

TEST(FeatureEstimator, ABiasHoldsNearWhereItWasMeasuredAndFadesFarther) {
  OracleModel model(kin::IcubKinematics{}, DefaultOracle());
  FeatureEstimator estimator;
  const JointVector q0 = Posture(0.0);
  estimator.RecordJoints(1'000'000'000, q0);
  const FeatureMeasurement m = OnlyMarker0Left(model, q0, 4.0);
  ASSERT_EQ(estimator.Correct(m, 1'010'000'000, &model), 1);
  auto bias_at = [&](const JointVector& q) {
    FeatureVector predicted = FeatureVector::Zero(), estimate = FeatureVector::Zero();
    model.Predict(q, &predicted, nullptr);
    estimator.Estimate(predicted, q, &estimate);
    return Eigen::Vector2d((estimate - predicted).segment<2>(0));
  };
  const double hold = estimator.config().bias_hold_rad;
  const double fade = estimator.config().bias_fade_rad;
  JointVector direction = JointVector::Ones().normalized();
  EXPECT_NEAR(bias_at(q0)(0), 4.0, 1e-9);
  EXPECT_NEAR(bias_at(q0 + 0.9 * hold * direction)(0), 4.0, 1e-9);  // within d0: in full
  EXPECT_NEAR(bias_at(q0 + (hold + fade) * direction)(0), 4.0 / std::exp(1.0), 1e-9);
  EXPECT_LT(bias_at(q0 + (hold + 5 * fade) * direction).norm(), 0.05);  // gone far away
  // The other markers of that eye take the seen one's bias (a rigid hand's model error is much
  // the same for all its markers), as far as it holds; the other eye's carry nothing.
  FeatureVector predicted = FeatureVector::Zero(), estimate = FeatureVector::Zero();
  model.Predict(q0, &predicted, nullptr);
  estimator.Estimate(predicted, q0, &estimate);
  for (int marker = 1; marker < kNumMarkers; ++marker) {
    const int left = FeatureIndex(marker, 0), right = FeatureIndex(marker, 2);
    EXPECT_NEAR(estimate(left) - predicted(left), 4.0, 1e-9) << "marker " << marker;
    EXPECT_EQ(estimate(right) - predicted(right), 0.0) << "marker " << marker;
  }
  const JointVector far = q0 + (hold + fade) * direction;
  model.Predict(far, &predicted, nullptr);
  estimator.Estimate(predicted, far, &estimate);
  EXPECT_NEAR(estimate(FeatureIndex(2, 0)) - predicted(FeatureIndex(2, 0)), 4.0 / std::exp(1.0),
              1e-9);
  FeatureEstimator alone(EstimatorConfig{.share_bias = false});
  alone.RecordJoints(1'000'000'000, q0);
  ASSERT_EQ(alone.Correct(m, 1'010'000'000, &model), 1);
  model.Predict(q0, &predicted, nullptr);
  alone.Estimate(predicted, q0, &estimate);
  EXPECT_EQ((estimate - predicted).segment<kNumFeatures - 2>(2).cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
}  // namespace cubreach::control
