#pragma once

/// @file
/// The scenario's environment as shapes in the world frame: the table (a top on four legs),
/// the ball, the extra objects and the calibration board.

#include <vector>

#include "sim/robot_model.h"
#include "sim/scenario.h"

namespace cubreach::sim {

/// The table's top and legs (X_FrameShape is the pose in the world). Empty when disabled.
std::vector<Shape> TableShapes(const TableConfig& table);
/// The ball as a shape posed in the world.
Shape BallShape(const BallConfig& ball);
/// An extra object as a shape posed in the world.
Shape ObjectShapeOf(const ObjectConfig& object, int index);
/// The calibration board's plate and black squares, posed in the board frame (see
/// CalibrationBoardConfig); drawn only (collides false).
std::vector<Shape> CalibrationBoardShapes(const CalibrationBoardConfig& board);
/// The board frame in the world at one of its poses.
Eigen::Isometry3d X_WorldBoard(const BoardPoseConfig& pose);
/// Rotation from roll, pitch, yaw [deg] about fixed x, y, z.
Eigen::Matrix3d RotationFromRpyDeg(const std::array<double, 3>& rpy_deg);

}  // namespace cubreach::sim
