#pragma once

/// @file
/// The hand's pose from the markers both eyes see: each is triangulated, and the rigid motion
/// that best carries the markers' known hand-frame positions onto those points (Kabsch's
/// least squares, by SVD) is the hand's pose. A marker the eyes cannot see (the palm, turned
/// to the table over the ball) is then located from the others.
///
/// Real-time safe: fixed-size Eigen, no allocation, no exception.

#include <array>

#include <Eigen/Geometry>

#include "control/dataset.h"
#include "control/feature_model.h"
#include "control/gaze/stereo_rig.h"

namespace cubreach::control {

struct RigidFit {
  bool valid{false};
  Eigen::Isometry3d X_RootHand{Eigen::Isometry3d::Identity()};
  double rms_m{0.0};  ///< RMS distance of the fitted points from their measured positions
  int points{0};      ///< how many were used
};

/// The rigid motion X minimising Σ ‖X·p_Hand[i] − p_Root[i]‖² over the points with `use[i]`;
/// invalid with fewer than three, or when they are (nearly) collinear.
RigidFit FitRigidMotion(const std::array<Eigen::Vector3d, kNumMarkers>& p_Hand,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_Root,
                        const std::array<bool, kNumMarkers>& use);

/// Locates, in one stereo measurement, the marker points the eyes did not see: every marker
/// seen by both eyes is triangulated (kept within `max_reprojection_px`), the hand is fitted
/// to those (kept within `max_fit_rms_m`), and each missing point is projected. `features`
/// and `valid` are in FeatureModel order (u and v valid together); located points are written
/// and marked valid. Returns how many points (marker × eye) were located; 0 with no fit.
int LocateUnseenMarkers(const StereoRig& rig,
                        const std::array<Eigen::Vector3d, kNumMarkers>& p_HandMarker,
                        double max_fit_rms_m, double max_reprojection_px, FeatureVector* features,
                        std::array<bool, kNumFeatures>* valid);

/// Babbling that never sees a marker (the palm, turned away from the eyes in the whole box)
/// leaves its networks to extrapolate. This adds, for every pose of `dataset` where a marker
/// was seen by neither eye, the marker as located from the others at that pose
/// (LocateUnseenMarkers with `rig`, the cameras the dataset was babbled with): the same
/// estimate the controller servoes on while reaching. Points that would fall outside the
/// image are not added. In a dataset babbled with the head moving, a pose away from the
/// reference view (`rig`'s) is located with the eyes at its own head posture, through
/// `kinematics` (without them such poses are left alone). Returns the observations added. Not
/// real-time.
int AddLocatedMarkers(const StereoRig& rig, double max_fit_rms_m, BabblingDataset* dataset,
                      const kinematics::IcubKinematics* kinematics = nullptr);

}  // namespace cubreach::control
