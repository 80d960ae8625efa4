// The set-point limiter: whatever is asked, set-points stay inside the limits less the margin
// and move no faster than the speed limit.

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "control/safety/setpoint_limiter.h"

namespace cubreach::control {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::vector<hal::JointLimits> Limits() {
  return {{-1.0, 1.0, 2.0}, {0.0, 0.5, 1.0}, {-2.0, -1.0, 4.0}};
}

TEST(SetpointLimiter, ClampsIntoTheBoxLessTheMargin) {
  SetpointLimiter limiter;
  SetpointLimiterConfig config;
  config.position_margin_deg = 2.0;
  config.velocity_fraction = 1.0;
  config.max_velocity_deg_s = 0.0;
  limiter.Configure(Limits(), config);
  EXPECT_NEAR(limiter.min_position(0), -1.0 + 2.0 * kDeg, 1e-12);
  EXPECT_NEAR(limiter.max_position(1), 0.5 - 2.0 * kDeg, 1e-12);
  ASSERT_TRUE(limiter.Reset(std::vector<double>{0.0, 0.25, -1.5}));
  std::vector<double> out(3);
  // A huge step: 10 s of cycles at most gets there, never beyond.
  std::vector<double> desired{100.0, -100.0, 0.0};
  for (int i = 0; i < 10000; ++i) {
    const LimitReport r = limiter.Limit(desired, 0.001, out);
    EXPECT_FALSE(r.rejected);
    EXPECT_NE(r.position_clamped, 0u);
  }
  EXPECT_NEAR(out[0], limiter.max_position(0), 1e-12);
  EXPECT_NEAR(out[1], limiter.min_position(1), 1e-12);
  EXPECT_NEAR(out[2], limiter.max_position(2), 1e-12);
}

TEST(SetpointLimiter, NeverExceedsTheSpeedLimit) {
  SetpointLimiter limiter;
  SetpointLimiterConfig config;
  config.velocity_fraction = 0.5;
  config.max_velocity_deg_s = 30.0;  // caps joint 2 (0.5 × 4 rad/s > 30 deg/s)
  limiter.Configure(Limits(), config);
  EXPECT_NEAR(limiter.max_velocity(0), std::min(1.0, 30.0 * kDeg), 1e-12);
  EXPECT_NEAR(limiter.max_velocity(2), 30.0 * kDeg, 1e-12);
  ASSERT_TRUE(limiter.Reset(std::vector<double>{0.0, 0.25, -1.5}));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> wild(-10.0, 10.0);
  std::vector<double> out(3), previous{0.0, 0.25, -1.5};
  const double dt = 0.002;
  for (int i = 0; i < 5000; ++i) {
    std::vector<double> desired{wild(rng), wild(rng), wild(rng)};
    limiter.Limit(desired, dt, out);
    for (int j = 0; j < 3; ++j) {
      EXPECT_LE(std::abs(out[j] - previous[j]), limiter.max_velocity(j) * dt + 1e-12);
      EXPECT_GE(out[j], limiter.min_position(j) - 1e-12);
      EXPECT_LE(out[j], limiter.max_position(j) + 1e-12);
    }
    previous = out;
  }
}

TEST(SetpointLimiter, StartedOutsideTheBoxComesInSmoothly) {
  SetpointLimiter limiter;
  SetpointLimiterConfig config;
  config.position_margin_deg = 5.0;
  config.velocity_fraction = 1.0;
  config.max_velocity_deg_s = 10.0;
  limiter.Configure(Limits(), config);
  // Inside the hard limit, outside the margin box.
  const double start = 1.0 - 1.0 * kDeg;
  ASSERT_TRUE(limiter.Reset(std::vector<double>{start, 0.25, -1.5}));
  std::vector<double> out(3);
  double previous = start;
  for (int i = 0; i < 2000; ++i) {
    limiter.Limit(std::vector<double>{start, 0.25, -1.5}, 0.001, out);
    EXPECT_LE(out[0], previous + 1e-15);  // only inwards
    EXPECT_LE(previous - out[0], 10.0 * kDeg * 0.001 + 1e-12);
    previous = out[0];
  }
  EXPECT_NEAR(out[0], limiter.max_position(0), 1e-12);
}

TEST(SetpointLimiter, NonFiniteRequestsHoldTheLastSetpoint) {
  SetpointLimiter limiter;
  limiter.Configure(Limits(), {});
  ASSERT_TRUE(limiter.Reset(std::vector<double>{0.1, 0.2, -1.2}));
  std::vector<double> out(3);
  const LimitReport r = limiter.Limit(std::vector<double>{NAN, 0.2, -1.2}, 0.001, out);
  EXPECT_TRUE(r.rejected);
  EXPECT_EQ(out, (std::vector<double>{0.1, 0.2, -1.2}));
  EXPECT_TRUE(limiter.Limit(std::vector<double>{0.1, 0.2}, 0.001, out).rejected);  // wrong size
  EXPECT_TRUE(limiter.Limit(std::vector<double>{0.1, 0.2, -1.2}, NAN, out).rejected);
  EXPECT_FALSE(limiter.Reset(std::vector<double>{0.0, INFINITY, 0.0}));
}

// New limits reach a running limiter without a jump: it keeps its last set-point and moves
// from there at the new speed, into the new box.
TEST(SetpointLimiter, TakesNewLimitsKeepingItsLastSetpoint) {
  SetpointLimiterConfig wide;
  wide.position_margin_deg = 0.0;
  wide.velocity_fraction = 1.0;
  SetpointLimiter running;
  running.Configure(Limits(), wide);
  ASSERT_TRUE(running.Reset(std::vector<double>{0.9, 0.45, -1.05}));

  SetpointLimiterConfig narrow = wide;
  narrow.position_margin_deg = 10.0;
  narrow.max_velocity_deg_s = 20.0;
  SetpointLimiter configured;
  configured.Configure(Limits(), narrow);
  running.TakeLimitsOf(configured);
  ASSERT_TRUE(running.has_last());
  EXPECT_EQ(running.last(0), 0.9);
  EXPECT_EQ(running.last(1), 0.45);
  EXPECT_EQ(running.max_position(0), configured.max_position(0));
  EXPECT_EQ(running.max_velocity(0), 20.0 * kDeg);

  // From the kept set-point into the narrower box, never faster than the new speed.
  std::vector<double> out(3);
  std::vector<double> previous{0.9, 0.45, -1.05};
  for (int i = 0; i < 2000; ++i) {
    running.Limit(std::vector<double>{1.0, 0.5, -1.0}, 0.001, out);
    for (std::size_t j = 0; j < 3; ++j) {
      EXPECT_LE(std::abs(out[j] - previous[j]), 20.0 * kDeg * 0.001 + 1e-12) << j;
    }
    previous = out;
  }
  EXPECT_NEAR(out[0], configured.max_position(0), 1e-12);

  // A limiter that never had a set-point takes none; one of another size drops its own.
  SetpointLimiter fresh;
  fresh.TakeLimitsOf(configured);
  EXPECT_FALSE(fresh.has_last());
  SetpointLimiter two;
  two.Configure(std::vector<hal::JointLimits>{{-1.0, 1.0, 2.0}, {0.0, 0.5, 1.0}}, wide);
  ASSERT_TRUE(two.Reset(std::vector<double>{0.0, 0.1}));
  two.TakeLimitsOf(configured);
  EXPECT_EQ(two.num_joints(), 3);
  EXPECT_FALSE(two.has_last());
}

TEST(SetpointLimiter, RefusesImpossibleConfigurations) {
  SetpointLimiter limiter;
  SetpointLimiterConfig config;
  config.position_margin_deg = 20.0;  // more than half of joint 1's 0.5 rad range
  EXPECT_THROW(limiter.Configure(Limits(), config), std::invalid_argument);
  std::vector<hal::JointLimits> no_speed{{-1.0, 1.0, 0.0}};
  EXPECT_THROW(limiter.Configure(no_speed, {}), std::invalid_argument);
  EXPECT_THROW(limiter.Configure({}, {}), std::invalid_argument);
  std::vector<hal::JointLimits> many(kMaxLimitedJoints + 1, {-1.0, 1.0, 1.0});
  EXPECT_THROW(limiter.Configure(many, {}), std::invalid_argument);
}

}  // namespace
}  // namespace cubreach::control
