#include "sim/ode_util.h"

#include <algorithm>
#include <array>
#include <mutex>

namespace cubreach::sim::ode {

void EnsureInitialised() {
  static std::once_flag once;
  std::call_once(once, [] { dInitODE2(0); });
  thread_local bool thread_ready = false;
  if (!thread_ready) {
    dAllocateODEDataForThread(dAllocateMaskAll);
    thread_ready = true;
  }
}

dGeomID CreateGeom(dSpaceID space, const Shape& shape) {
  switch (shape.kind) {
    case ShapeKind::kBox:
      return dCreateBox(space, shape.size.x(), shape.size.y(), shape.size.z());
    case ShapeKind::kSphere:
      return dCreateSphere(space, shape.size.x());
    case ShapeKind::kCylinder:
      return dCreateCylinder(space, shape.size.x(), shape.size.y());
    case ShapeKind::kCapsule:
      return dCreateCapsule(space, shape.size.x(), shape.size.y());
  }
  return nullptr;
}

void SetGeomPose(dGeomID geom, const Eigen::Isometry3d& X_World) {
  dMatrix3 R;
  ToOde(X_World.linear(), R);
  dGeomSetPosition(geom, X_World.translation().x(), X_World.translation().y(),
                   X_World.translation().z());
  dGeomSetRotation(geom, R);
}

Eigen::Isometry3d BodyPose(dBodyID body) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = FromOde(dBodyGetRotation(body));
  X.translation() = FromOdeVector(dBodyGetPosition(body));
  return X;
}

double Penetration(dGeomID a, dGeomID b) {
  std::array<dContactGeom, 16> contacts{};
  const int n =
      dCollide(a, b, static_cast<int>(contacts.size()), contacts.data(), sizeof(dContactGeom));
  double depth = 0.0;
  for (int i = 0; i < n; ++i) depth = std::max(depth, contacts[static_cast<std::size_t>(i)].depth);
  return depth;
}

}  // namespace cubreach::sim::ode
