#include "control/gaze/marker_calibration.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "control/gaze/stereo_rig.h"
#include "kinematics/camera.h"

namespace cubreach::control {

namespace {

// One observation with the hand and the eyes where the kinematics put them at its pose.
struct Placed {
  Eigen::Isometry3d X_RootHand;
  std::array<Eigen::Isometry3d, 2> X_CameraRoot;
  std::array<bool, 2> seen;
  std::array<Eigen::Vector2d, 2> uv;
  std::array<bool, 2> kept{true, true};
};

double Median(std::vector<double> values) {
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

}  // namespace

std::vector<MarkerEstimate> EstimateHandMarkers(const BabblingDataset& dataset,
                                                const kinematics::IcubKinematics& kinematics,
                                                const MarkerCalibrationOptions& options) {
  const DatasetHeader& header = dataset.header();
  std::array<hal::CameraIntrinsics, 2> eyes{header.cameras.front().ToIntrinsics(),
                                            header.cameras.back().ToIntrinsics()};
  const auto num_markers = header.markers.size();
  std::vector<std::vector<Placed>> placed(num_markers);
  std::vector<std::vector<Eigen::Vector3d>> triangulated(num_markers);
  for (const Observation& o : dataset.observations()) {
    if (o.marker < 0 || static_cast<std::size_t>(o.marker) >= num_markers) continue;
    kinematics::ArmAngles arm{};
    for (int i = 0; i < kNumModelJoints; ++i) arm[static_cast<std::size_t>(i)] = o.q(i);
    arm[kNumModelJoints] = header.held_joint.position_rad;
    const StereoRig rig = StereoRig::FromHead(kinematics, header.torso_rad, o.head, eyes[0]);
    Placed p;
    p.X_RootHand = kinematics.X_RootHand(options.arm, header.torso_rad, arm);
    p.X_CameraRoot = rig.X_CameraRoot;
    p.seen = o.seen;
    p.uv = {Eigen::Vector2d(o.s[0], o.s[1]), Eigen::Vector2d(o.s[2], o.s[3])};
    if (o.seen[0] && o.seen[1]) {
      const Triangulation t = Triangulate(rig, p.uv);
      if (t.valid)
        triangulated[static_cast<std::size_t>(o.marker)].push_back(p.X_RootHand.inverse() *
                                                                   t.p_Root);
    }
    placed[static_cast<std::size_t>(o.marker)].push_back(p);
  }

  std::vector<MarkerEstimate> out(num_markers);
  for (std::size_t m = 0; m < num_markers; ++m) {
    MarkerEstimate& e = out[m];
    e.name = header.markers[m].name;
    e.poses = static_cast<int>(placed[m].size());
    e.stereo_poses = static_cast<int>(triangulated[m].size());
    if (triangulated[m].empty()) continue;
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> values;
      for (const Eigen::Vector3d& p : triangulated[m]) values.push_back(p(axis));
      e.p_Hand(axis) = Median(values);
    }
    // Gauss–Newton on Σ ‖π(X_CameraRoot · X_RootHand · p) − uv‖² over the kept observations.
    Eigen::Vector3d p = e.p_Hand;
    double sum_squares = 0.0;
    int coordinates = 0;
    for (int iteration = 0; iteration < options.iterations; ++iteration) {
      // Once the start's error is gone (a few steps), leave out the observations that do not
      // fit: deciding on the median start would drop good ones.
      const bool reject = iteration == options.iterations / 3;
      Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
      Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
      sum_squares = 0.0;
      coordinates = 0;
      for (Placed& obs : placed[m]) {
        for (std::size_t eye = 0; eye < 2; ++eye) {
          if (!obs.seen[eye] || !obs.kept[eye]) continue;
          const Eigen::Isometry3d X_CameraHand = obs.X_CameraRoot[eye] * obs.X_RootHand;
          const Eigen::Vector3d p_Camera = X_CameraHand * p;
          Eigen::Vector2d uv;
          if (!kinematics::Project(eyes[eye], p_Camera, &uv)) {
            obs.kept[eye] = false;
            continue;
          }
          const Eigen::Vector2d r = uv - obs.uv[eye];
          if (reject && r.norm() > options.outlier_px) {
            obs.kept[eye] = false;
            continue;
          }
          const Eigen::Matrix<double, 2, 3> J =
              kinematics::ProjectionJacobian(eyes[eye], p_Camera) * X_CameraHand.linear();
          JtJ += J.transpose() * J;
          Jtr += J.transpose() * r;
          sum_squares += r.squaredNorm();
          coordinates += 2;
        }
      }
      if (coordinates < 3) break;
      p -= JtJ.ldlt().solve(Jtr);
    }
    e.valid = coordinates >= 3 && p.allFinite();
    if (!e.valid) continue;
    e.p_Hand = p;
    e.rms_px = std::sqrt(sum_squares / coordinates);
    for (const Placed& obs : placed[m]) {
      for (std::size_t eye = 0; eye < 2; ++eye)
        e.outliers += obs.seen[eye] && !obs.kept[eye] ? 1 : 0;
    }
    double spread = 0.0;
    for (const Eigen::Vector3d& t : triangulated[m]) spread += (t - p).squaredNorm();
    e.spread_m = std::sqrt(spread / static_cast<double>(triangulated[m].size()));
  }
  return out;
}

}  // namespace cubreach::control
