#include "control/gaze/hand_pose.h"

#include <cmath>
#include <map>
#include <vector>

#include <Eigen/SVD>

#include "control/forward_model.h"

namespace cubreach::control {

RigidFit FitRigidMotion(const std::array<Eigen::Vector3d, kNumMarkers>& p_Hand,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_Root,
                        const std::array<bool, kNumMarkers>& use) {
  RigidFit fit;
  Eigen::Vector3d mean_hand = Eigen::Vector3d::Zero(), mean_root = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (!use[i]) continue;
    mean_hand += p_Hand[i];
    mean_root += p_Root[i];
    ++fit.points;
  }
  if (fit.points < 3) return fit;
  mean_hand /= fit.points;
  mean_root /= fit.points;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (use[i]) covariance += (p_Hand[i] - mean_hand) * (p_Root[i] - mean_root).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  // Collinear points leave the rotation about their line undetermined.
  const Eigen::Vector3d s = svd.singularValues();
  if (!(s(1) > 1e-6 * s(0)) || !std::isfinite(s(0))) return fit;
  Eigen::Matrix3d reflect = Eigen::Matrix3d::Identity();
  reflect(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d R = svd.matrixV() * reflect * svd.matrixU().transpose();
  fit.X_RootHand.linear() = R;
  fit.X_RootHand.translation() = mean_root - R * mean_hand;
  double sum2 = 0.0;
  for (std::size_t i = 0; i < use.size(); ++i) {
    if (use[i]) sum2 += (fit.X_RootHand * p_Hand[i] - p_Root[i]).squaredNorm();
  }
  fit.rms_m = std::sqrt(sum2 / fit.points);
  fit.valid = std::isfinite(fit.rms_m);
  return fit;
}

int LocateUnseenMarkers(const StereoRig& rig,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_HandMarker,
                        double max_fit_rms_m, double max_reprojection_px, FeatureVector* features,
                        std::array<bool, kNumFeatures>* valid) {
  std::array<Eigen::Vector3d, kNumMarkers> p_Root{};
  std::array<bool, kNumMarkers> seen{};
  for (int m = 0; m < kNumMarkers; ++m) {
    const int l = FeatureIndex(m, kUL), r = FeatureIndex(m, kUR);
    if (!(*valid)[static_cast<std::size_t>(l)] || !(*valid)[static_cast<std::size_t>(r)]) continue;
    const StereoPoint uv{Eigen::Vector2d((*features)(l), (*features)(l + 1)),
                         Eigen::Vector2d((*features)(r), (*features)(r + 1))};
    const Triangulation t = Triangulate(rig, uv);
    if (!t.valid || t.reprojection_rms_px > max_reprojection_px) continue;
    p_Root[static_cast<std::size_t>(m)] = t.p_Root;
    seen[static_cast<std::size_t>(m)] = true;
  }
  const RigidFit fit = FitRigidMotion(p_HandMarker, p_Root, seen);
  if (!fit.valid || fit.rms_m > max_fit_rms_m) return 0;
  int located = 0;
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int e = 0; e < 2; ++e) {
      const int i = FeatureIndex(m, 2 * e);
      if ((*valid)[static_cast<std::size_t>(i)]) continue;
      Eigen::Vector2d uv;
      if (!rig.Project(fit.X_RootHand * p_HandMarker[static_cast<std::size_t>(m)], e, &uv)) {
        continue;
      }
      (*features)(i) = uv.x();
      (*features)(i + 1) = uv.y();
      (*valid)[static_cast<std::size_t>(i)] = true;
      (*valid)[static_cast<std::size_t>(i + 1)] = true;
      ++located;
    }
  }
  return located;
}

int AddLocatedMarkers(const StereoRig& rig, double max_fit_rms_m, BabblingDataset* dataset,
                      const kinematics::IcubKinematics* kinematics) {
  const DatasetHeader& header = dataset->header();
  if (dataset->num_markers() != kNumMarkers) return 0;
  std::array<Eigen::Vector3d, kNumMarkers> p_HandMarker;
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = header.markers[static_cast<std::size_t>(m)].p_hand_m;
    p_HandMarker[static_cast<std::size_t>(m)] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  // One measurement per pose, in the order the poses come.
  struct Pose {
    std::int64_t pose{0};
    JointVector q{JointVector::Zero()};
    FeatureVector features{FeatureVector::Zero()};
    std::array<bool, kNumFeatures> valid{};
    std::array<bool, kNumMarkers> observed{};
    std::array<double, 6> head{};
  };
  std::vector<Pose> poses;
  std::map<std::int64_t, std::size_t> index;
  for (const Observation& o : dataset->observations()) {
    const auto [at, added] = index.try_emplace(o.pose, poses.size());
    if (added) {
      Pose fresh;
      fresh.pose = o.pose;
      fresh.q = o.q;
      fresh.head = o.head;
      poses.push_back(fresh);
    }
    Pose& pose = poses[at->second];
    pose.observed[static_cast<std::size_t>(o.marker)] = true;
    for (int e = 0; e < 2; ++e) {
      if (!o.seen[static_cast<std::size_t>(e)]) continue;
      const int i = FeatureIndex(o.marker, 2 * e);
      pose.features(i) = o.s[static_cast<std::size_t>(2 * e)];
      pose.features(i + 1) = o.s[static_cast<std::size_t>(2 * e + 1)];
      pose.valid[static_cast<std::size_t>(i)] = pose.valid[static_cast<std::size_t>(i + 1)] = true;
    }
  }
  constexpr double kMaxReprojectionPx = 1.5;
  const hal::CameraIntrinsics& k = rig.intrinsics;
  int added = 0;
  for (Pose& pose : poses) {
    const std::array<bool, kNumFeatures> measured = pose.valid;
    const bool at_reference = pose.head == header.head_rad;
    if (!at_reference && kinematics == nullptr) continue;
    const StereoRig eyes = at_reference ? rig : EyesAt(*kinematics, header, pose.head);
    if (LocateUnseenMarkers(eyes, p_HandMarker, max_fit_rms_m, kMaxReprojectionPx, &pose.features,
                            &pose.valid) == 0) {
      continue;
    }
    for (int m = 0; m < kNumMarkers; ++m) {
      if (pose.observed[static_cast<std::size_t>(m)]) continue;
      Observation o;
      o.pose = pose.pose;
      o.marker = m;
      o.q = pose.q;
      o.head = pose.head;
      o.p_hand_m = header.markers[static_cast<std::size_t>(m)].p_hand_m;
      for (int e = 0; e < 2; ++e) {
        const int i = FeatureIndex(m, 2 * e);
        const double u = pose.features(i), v = pose.features(i + 1);
        const bool inside = pose.valid[static_cast<std::size_t>(i)] &&
                            !measured[static_cast<std::size_t>(i)] && u >= 0.0 && v >= 0.0 &&
                            u < k.width && v < k.height;
        o.seen[static_cast<std::size_t>(e)] = inside;
        o.s[static_cast<std::size_t>(2 * e)] = inside ? u : 0.0;
        o.s[static_cast<std::size_t>(2 * e + 1)] = inside ? v : 0.0;
      }
      if (!o.seen[0] && !o.seen[1]) continue;
      dataset->Add(o);
      ++added;
    }
  }
  return added;
}

}  // namespace cubreach::control
