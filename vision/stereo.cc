#include "vision/stereo.h"

#include <cmath>

#include <Eigen/Cholesky>

namespace cubreach::vision {

const char* ToString(TriangulationStatus status) {
  switch (status) {
    case TriangulationStatus::kOk: return "ok";
    case TriangulationStatus::kNonFinite: return "non-finite input or undistortion failed";
    case TriangulationStatus::kParallelRays: return "the rays are parallel";
    case TriangulationStatus::kBehindCamera: return "the point is behind a camera";
  }
  return "?";
}

namespace {

constexpr double kMinDepth = 1e-9;  // [m]

// OpenCV's distortion of normalised coordinates.
Eigen::Vector2d Distort(const hal::CameraIntrinsics& k, const Eigen::Vector2d& xy) {
  const double k1 = k.distortion[0], k2 = k.distortion[1], p1 = k.distortion[2],
               p2 = k.distortion[3], k3 = k.distortion[4];
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

}  // namespace

bool ProjectPoint(const hal::CameraIntrinsics& k, const Eigen::Vector3d& p_Camera,
                  Eigen::Vector2d* uv) {
  if (!(p_Camera.z() > kMinDepth)) return false;
  const Eigen::Vector2d d = Distort(k, p_Camera.head<2>() / p_Camera.z());
  const Eigen::Vector2d out{k.fx * d.x() + k.cx, k.fy * d.y() + k.cy};
  if (!out.allFinite()) return false;
  *uv = out;
  return true;
}

bool Undistort(const hal::CameraIntrinsics& k, const Eigen::Vector2d& uv, Eigen::Vector2d* xy) {
  if (!uv.allFinite() || !(k.fx > 0.0) || !(k.fy > 0.0)) return false;
  const Eigen::Vector2d distorted{(uv.x() - k.cx) / k.fx, (uv.y() - k.cy) / k.fy};
  bool any = false;
  for (double c : k.distortion) any = any || c != 0.0;
  if (!any) {
    *xy = distorted;
    return true;
  }
  // x ← (x_d − tangential(x)) / radial(x), as cv::undistortPoints; a few more iterations and
  // a convergence test, so that a point it cannot undistort is reported.
  Eigen::Vector2d x = distorted;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d error = Distort(k, x) - distorted;
    if (error.norm() < 1e-14) break;
    const double k1 = k.distortion[0], k2 = k.distortion[1], p1 = k.distortion[2],
                 p2 = k.distortion[3], k3 = k.distortion[4];
    const double r2 = x.squaredNorm();
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const Eigen::Vector2d tangential{2.0 * p1 * x.x() * x.y() + p2 * (r2 + 2.0 * x.x() * x.x()),
                                     p1 * (r2 + 2.0 * x.y() * x.y()) + 2.0 * p2 * x.x() * x.y()};
    if (!(std::abs(radial) > 1e-12)) return false;
    x = (distorted - tangential) / radial;
    if (!x.allFinite()) return false;
  }
  if ((Distort(k, x) - distorted).norm() > 1e-9) return false;
  *xy = x;
  return true;
}

Triangulation Triangulate(const hal::CameraIntrinsics& left, const Eigen::Isometry3d& X_WorldLeft,
                          const Eigen::Vector2d& uv_left, const hal::CameraIntrinsics& right,
                          const Eigen::Isometry3d& X_WorldRight, const Eigen::Vector2d& uv_right,
                          int max_iterations) {
  Triangulation out;
  if (!X_WorldLeft.matrix().allFinite() || !X_WorldRight.matrix().allFinite()) return out;
  Eigen::Vector2d xy[2];
  if (!Undistort(left, uv_left, &xy[0]) || !Undistort(right, uv_right, &xy[1])) return out;
  const Eigen::Isometry3d* poses[2] = {&X_WorldLeft, &X_WorldRight};
  const hal::CameraIntrinsics* ks[2] = {&left, &right};
  const Eigen::Vector2d uvs[2] = {uv_left, uv_right};
  Eigen::Vector3d origin[2], dir[2];
  for (int e = 0; e < 2; ++e) {
    origin[e] = poses[e]->translation();
    dir[e] = (poses[e]->linear() * Eigen::Vector3d(xy[e].x(), xy[e].y(), 1.0)).normalized();
  }
  // Closest approach of the rays o + s·d.
  const double b = dir[0].dot(dir[1]);
  const Eigen::Vector3d w0 = origin[0] - origin[1];
  const double d = dir[0].dot(w0), e = dir[1].dot(w0);
  const double denom = 1.0 - b * b;
  out.ray_angle_rad = std::acos(std::min(1.0, std::abs(b)));
  if (!(denom > 1e-14)) {
    out.status = TriangulationStatus::kParallelRays;
    return out;
  }
  const double s = (b * e - d) / denom, t = (e - b * d) / denom;
  Eigen::Vector3d p = 0.5 * ((origin[0] + s * dir[0]) + (origin[1] + t * dir[1]));
  // Gauss–Newton on the reprojection error in normalised coordinates scaled by the focal
  // lengths (pixels for an undistorted camera).
  auto cost_of = [&](const Eigen::Vector3d& q, Eigen::Matrix<double, 4, 3>* jac,
                     Eigen::Vector4d* res) {
    for (int i = 0; i < 2; ++i) {
      const Eigen::Vector3d c = poses[i]->inverse() * q;
      if (!(c.z() > kMinDepth)) return -1.0;
      const double iz = 1.0 / c.z();
      const double fx = ks[i]->fx, fy = ks[i]->fy;
      (*res)(2 * i) = fx * (c.x() * iz - xy[i].x());
      (*res)(2 * i + 1) = fy * (c.y() * iz - xy[i].y());
      if (jac != nullptr) {
        Eigen::Matrix<double, 2, 3> dproj;
        dproj << fx * iz, 0.0, -fx * c.x() * iz * iz, 0.0, fy * iz, -fy * c.y() * iz * iz;
        jac->block<2, 3>(2 * i, 0) = dproj * poses[i]->linear().transpose();
      }
    }
    return res->squaredNorm();
  };
  Eigen::Matrix<double, 4, 3> jac;
  Eigen::Vector4d res;
  double cost = cost_of(p, &jac, &res);
  if (cost < 0.0) {
    out.status = TriangulationStatus::kBehindCamera;
    return out;
  }
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::Matrix3d h = jac.transpose() * jac;
    const Eigen::Vector3d step = h.ldlt().solve(-jac.transpose() * res);
    if (!step.allFinite()) break;
    const Eigen::Vector3d next = p + step;
    Eigen::Matrix<double, 4, 3> jac_next;
    Eigen::Vector4d res_next;
    const double next_cost = cost_of(next, &jac_next, &res_next);
    if (!(next_cost >= 0.0) || next_cost >= cost) break;
    p = next, cost = next_cost, jac = jac_next, res = res_next;
    ++out.iterations;
    if (step.norm() <= 1e-12 * (1.0 + p.norm())) break;
  }
  // The reprojection error in pixels, with the distortion.
  double sum = 0.0;
  for (int i = 0; i < 2; ++i) {
    Eigen::Vector2d uv;
    if (!ProjectPoint(*ks[i], poses[i]->inverse() * p, &uv)) {
      out.status = TriangulationStatus::kBehindCamera;
      return out;
    }
    out.eye_error_px[static_cast<std::size_t>(i)] = (uv - uvs[i]).norm();
    sum += (uv - uvs[i]).squaredNorm();
  }
  out.reprojection_error_px = std::sqrt(sum / 2.0);
  out.p_World = p;
  out.status = TriangulationStatus::kOk;
  return out;
}

}  // namespace cubreach::vision
