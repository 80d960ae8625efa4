#pragma once

/// @file
/// Small helpers between Eigen and ODE (internal to sim/).

#include <ode/ode.h>

#include <Eigen/Geometry>

#include "sim/robot_model.h"

namespace cubreach::sim::ode {

/// Initialises ODE once per process and its data for the calling thread (idempotent).
void EnsureInitialised();

inline void ToOde(const Eigen::Matrix3d& R, dMatrix3 out) {
  // dMatrix3 is 3 rows of 4 (row-major, last column padding).
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[i * 4 + j] = R(i, j);
    out[i * 4 + 3] = 0.0;
  }
}

inline Eigen::Matrix3d FromOde(const dReal* R) {
  Eigen::Matrix3d M;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) M(i, j) = R[i * 4 + j];
  }
  return M;
}

inline Eigen::Vector3d FromOdeVector(const dReal* v) {
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

/// Creates the geom of `shape` in `space` (not placed).
dGeomID CreateGeom(dSpaceID space, const Shape& shape);

/// Places a geom that has no body.
void SetGeomPose(dGeomID geom, const Eigen::Isometry3d& X_World);

/// Pose of a body in the world.
Eigen::Isometry3d BodyPose(dBodyID body);

/// The deepest penetration between two geoms [m], 0 when they do not touch.
double Penetration(dGeomID a, dGeomID b);

}  // namespace cubreach::sim::ode
