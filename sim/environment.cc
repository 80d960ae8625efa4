#include "sim/environment.h"

#include <numbers>

namespace cubreach::sim {

Eigen::Matrix3d RotationFromRpyDeg(const std::array<double, 3>& rpy_deg) {
  const double k = std::numbers::pi / 180.0;
  return (Eigen::AngleAxisd(rpy_deg[2] * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy_deg[1] * k, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy_deg[0] * k, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::vector<Shape> TableShapes(const TableConfig& table) {
  std::vector<Shape> shapes;
  if (!table.enabled) return shapes;
  const Eigen::Vector3d top(table.top_centre[0], table.top_centre[1], table.top_centre[2]);
  Shape slab;
  slab.kind = ShapeKind::kBox;
  slab.size = Eigen::Vector3d(table.top_size[0], table.top_size[1], table.thickness);
  slab.X_FrameShape =
      Eigen::Isometry3d(Eigen::Translation3d(top - Eigen::Vector3d(0, 0, 0.5 * table.thickness)));
  slab.colour = table.colour;
  slab.role = ShapeRole::kTable;
  shapes.push_back(slab);
  const double leg_height = top.z() - table.thickness;
  if (leg_height > 0.0) {
    const double w = table.leg_width;
    for (double sx : {-1.0, 1.0}) {
      for (double sy : {-1.0, 1.0}) {
        Shape leg = slab;
        leg.size = Eigen::Vector3d(w, w, leg_height);
        leg.X_FrameShape = Eigen::Isometry3d(
            Eigen::Translation3d(top.x() + sx * (0.5 * table.top_size[0] - w),
                                 top.y() + sy * (0.5 * table.top_size[1] - w), 0.5 * leg_height));
        leg.colour = Colour{table.colour.r * 0.8, table.colour.g * 0.8, table.colour.b * 0.8};
        shapes.push_back(leg);
      }
    }
  }
  return shapes;
}

Shape BallShape(const BallConfig& ball) {
  Shape s;
  s.kind = ShapeKind::kSphere;
  s.size = Eigen::Vector3d(ball.radius, 0, 0);
  s.X_FrameShape =
      Eigen::Isometry3d(Eigen::Translation3d(ball.position[0], ball.position[1], ball.position[2]));
  s.colour = ball.colour;
  s.role = ShapeRole::kBall;
  return s;
}

Shape ObjectShapeOf(const ObjectConfig& object, int index) {
  Shape s;
  switch (object.shape) {
    case ObjectShape::kSphere:
      s.kind = ShapeKind::kSphere;
      s.size = Eigen::Vector3d(object.size.at(0), 0, 0);
      break;
    case ObjectShape::kBox:
      s.kind = ShapeKind::kBox;
      s.size = Eigen::Vector3d(object.size.at(0), object.size.at(1), object.size.at(2));
      break;
    case ObjectShape::kCylinder:
      s.kind = ShapeKind::kCylinder;
      s.size = Eigen::Vector3d(object.size.at(0), object.size.at(1), 0);
      break;
  }
  s.X_FrameShape = Eigen::Isometry3d::Identity();
  s.X_FrameShape.linear() = RotationFromRpyDeg(object.rotation_deg);
  s.X_FrameShape.translation() =
      Eigen::Vector3d(object.position[0], object.position[1], object.position[2]);
  s.colour = object.colour;
  s.role = ShapeRole::kObject;
  s.index = index;
  return s;
}

std::vector<Shape> CalibrationBoardShapes(const CalibrationBoardConfig& board) {
  const int nx = board.inner_corners[0], ny = board.inner_corners[1];
  const double s = board.square_m;
  constexpr double kPlate = 0.004, kInk = 0.001;  // thickness [m]
  std::vector<Shape> shapes;
  Shape plate;
  plate.kind = ShapeKind::kBox;
  plate.size =
      Eigen::Vector3d((nx + 1) * s + 2 * board.margin_m, (ny + 1) * s + 2 * board.margin_m, kPlate);
  // The plate's face a hair below the squares' (z = 0), so that depth never mixes them.
  plate.X_FrameShape = Eigen::Isometry3d(Eigen::Translation3d(0, 0, -kInk - 0.5 * kPlate));
  plate.colour = Colour{0.95, 0.95, 0.95};
  plate.role = ShapeRole::kBoard;
  plate.collides = false;
  shapes.push_back(plate);
  // Square (i, j) spans x in [(i − nx/2 − 1/2)·s, (i − nx/2 + 1/2)·s]: the inner corners sit at
  // (k + 1/2 − nx/2)·s, symmetric about the origin. Black where i + j is even (a corner square).
  for (int i = 0; i <= nx; ++i) {
    for (int j = 0; j <= ny; ++j) {
      if ((i + j) % 2 != 0) continue;
      Shape square = plate;
      square.size = Eigen::Vector3d(s, s, kInk);
      square.X_FrameShape = Eigen::Isometry3d(
          Eigen::Translation3d((i - 0.5 * nx) * s, (j - 0.5 * ny) * s, -0.5 * kInk));
      square.colour = Colour{0.04, 0.04, 0.04};
      shapes.push_back(square);
    }
  }
  return shapes;
}

Eigen::Isometry3d X_WorldBoard(const BoardPoseConfig& pose) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = RotationFromRpyDeg(pose.rotation_deg);
  X.translation() = Eigen::Vector3d(pose.position[0], pose.position[1], pose.position[2]);
  return X;
}

}  // namespace cubreach::sim
