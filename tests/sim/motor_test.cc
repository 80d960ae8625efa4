#include "sim/motor.h"

#include <cmath>

#include <gtest/gtest.h>

namespace cubreach::sim {
namespace {

MotorParameters Params() {
  MotorParameters p;
  p.min_position = -1.0;
  p.max_position = 1.5;
  p.max_velocity = 2.0;
  p.max_acceleration = 20.0;
  p.max_torque = 3.0;
  p.idle_friction = 0.05;
  p.position_gain = 60.0;
  p.velocity_timeout = 0.1;
  return p;
}

/// Integrates an ideal joint (it follows the commanded velocity exactly, as ODE's motor does
/// while the torque suffices) for `seconds`; returns the final position, records extremes.
struct Joint {
  double q{0.0};
  double t{0.0};
  double max_speed{0.0};
  double min_q{1e9}, max_q{-1e9};
  void Run(MotorBoard* board, double seconds, double dt = 0.001) {
    for (int i = 0; i < static_cast<int>(std::lround(seconds / dt)); ++i) {
      const MotorBoard::Output out = board->Update(q, dt, t);
      max_speed = std::max(max_speed, std::abs(out.velocity));
      q += out.velocity * dt;
      t += dt;
      min_q = std::min(min_q, q);
      max_q = std::max(max_q, q);
    }
  }
};

TEST(MotorBoard, IdleOrDisabledOnlyHasFriction) {
  MotorBoard board(Params(), 0.3);
  EXPECT_EQ(board.mode(), hal::ControlMode::kIdle);
  MotorBoard::Output out = board.Update(0.3, 0.001, 0.0);
  EXPECT_EQ(out.velocity, 0.0);
  EXPECT_EQ(out.max_torque, 0.05);
  board.SetMode(hal::ControlMode::kPosition, 0.3);  // not enabled: stays idle
  EXPECT_EQ(board.mode(), hal::ControlMode::kIdle);
  board.SetEnabled(true, 0.3);
  board.SetMode(hal::ControlMode::kPosition, 0.3);
  EXPECT_EQ(board.mode(), hal::ControlMode::kPosition);
  EXPECT_EQ(board.Update(0.3, 0.001, 0.0).max_torque, 3.0);
  board.SetEnabled(false, 0.3);
  EXPECT_EQ(board.mode(), hal::ControlMode::kIdle);
}

TEST(MotorBoard, PositionMoveAtTheReferenceSpeed) {
  MotorBoard board(Params(), 0.0);
  board.SetEnabled(true, 0.0);
  board.SetMode(hal::ControlMode::kPosition, 0.0);
  board.SetReferenceVelocity(0.5);
  board.SetPositionTarget(1.0);
  Joint joint;
  joint.Run(&board, 1.0);
  // Half way after ~1 s at 0.5 rad/s (plus the acceleration and the loop's lag).
  EXPECT_NEAR(joint.q, 0.5, 0.05);
  EXPECT_FALSE(board.motion_done());
  joint.Run(&board, 1.5);
  EXPECT_TRUE(board.motion_done());
  EXPECT_NEAR(joint.q, 1.0, 1e-6);
  EXPECT_LE(joint.max_speed, 0.5 + 0.05);  // feedforward plus a small loop correction
  EXPECT_LE(joint.max_q, 1.0 + 1e-9);      // no overshoot
}

TEST(MotorBoard, TargetsAreClippedToTheRange) {
  MotorBoard board(Params(), 0.0);
  board.SetEnabled(true, 0.0);
  board.SetMode(hal::ControlMode::kPosition, 0.0);
  board.SetReferenceVelocity(10.0);  // clipped to max_velocity
  EXPECT_DOUBLE_EQ(board.reference_velocity(), 2.0);
  board.SetPositionTarget(7.0);
  EXPECT_DOUBLE_EQ(board.target(), 1.5);
  Joint joint;
  joint.Run(&board, 3.0);
  EXPECT_LE(joint.max_q, 1.5);
  EXPECT_NEAR(joint.q, 1.5, 1e-6);
  EXPECT_LE(joint.max_speed, 2.0 + 1e-12);
}

TEST(MotorBoard, DirectModeTracksSetPointsAtOnceWithinTheVelocityLimit) {
  MotorBoard board(Params(), 0.0);
  board.SetEnabled(true, 0.0);
  board.SetMode(hal::ControlMode::kDirect, 0.0);
  board.SetPositionTarget(0.02);
  Joint joint;
  joint.Run(&board, 0.1);
  EXPECT_NEAR(joint.q, 0.02, 1e-4);  // time constant 1/60 s
  board.SetPositionTarget(-5.0);     // far, clipped
  joint.Run(&board, 2.0);
  EXPECT_LE(joint.max_speed, 2.0 + 1e-12);
  EXPECT_GE(joint.min_q, -1.0);
  EXPECT_NEAR(joint.q, -1.0, 1e-6);
}

TEST(MotorBoard, VelocityModeStopsWithoutNewCommandsAndAtTheLimits) {
  MotorBoard board(Params(), 0.0);
  board.SetEnabled(true, 0.0);
  board.SetMode(hal::ControlMode::kVelocity, 0.0);
  board.SetVelocityTarget(1.0, 0.0);
  Joint joint;
  joint.Run(&board, 0.05);
  EXPECT_GT(joint.q, 0.02);
  const double before = joint.q;
  joint.Run(&board, 0.5);  // the 0.1 s timeout has passed: it stops
  EXPECT_LT(joint.q - before, 0.12);
  const double stopped = joint.q;
  joint.Run(&board, 0.5);
  EXPECT_NEAR(joint.q, stopped, 1e-6);
  // Keep commanding towards the upper limit: it stops there, never past it.
  for (int i = 0; i < 300; ++i) {
    board.SetVelocityTarget(5.0, joint.t);
    joint.Run(&board, 0.01);
  }
  EXPECT_LE(joint.max_q, 1.5);
  EXPECT_NEAR(joint.q, 1.5, 1e-3);
  EXPECT_LE(joint.max_speed, 2.0 + 1e-12);
}

TEST(MotorBoard, PushedBeyondALimitItDrivesBack) {
  MotorBoard board(Params(), 1.0);
  board.SetEnabled(true, 1.0);
  board.SetMode(hal::ControlMode::kPosition, 1.0);
  board.SetPositionTarget(1.5);
  const MotorBoard::Output out = board.Update(1.6, 0.001, 0.0);  // e.g. after a collision
  EXPECT_LT(out.velocity, 0.0);
}

TEST(MotorBoard, ModeChangesHoldThePosition) {
  MotorBoard board(Params(), 0.0);
  board.SetEnabled(true, 0.0);
  board.SetMode(hal::ControlMode::kPosition, 0.0);
  board.SetPositionTarget(1.0);
  Joint joint;
  joint.Run(&board, 0.5);
  const double q = joint.q;
  board.SetMode(hal::ControlMode::kPosition, q);
  EXPECT_DOUBLE_EQ(board.target(), q);
  joint.Run(&board, 0.5);
  EXPECT_NEAR(joint.q, q, 0.01);
}

}  // namespace
}  // namespace cubreach::sim
