#pragma once

/// @file
/// Where the hand markers are on the hand (`controller.hand_markers_m`), measured rather than
/// guessed: from a babbling dataset — the markers seen at many hand postures — and the robot's
/// known kinematics (the arm's forward kinematics puts the hand, the head's the eyes).
///
/// For each marker, every pose that saw it in both eyes is triangulated and carried into the
/// hand frame; the component-wise median of those points starts a Gauss–Newton fit of the one
/// hand-frame point whose projections best match every observation (one eye or both), in
/// pixels. Observations further than `outlier_px` from the fit (a blob that was not the
/// marker, a marker half hidden) are left out once the fit has settled.
///
/// The dataset's own marker positions (its header, the px py pz columns) are not used: they
/// are what is being measured. Not real-time.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "control/dataset.h"
#include "kinematics/frames.h"

namespace cubreach::control {

struct MarkerCalibrationOptions {
  kinematics::Side arm{kinematics::Side::kRight};
  double outlier_px{3.0};  ///< observations further from the fit are left out
  int iterations{15};
};

struct MarkerEstimate {
  std::string name;
  bool valid{false};                ///< false: no pose saw it in both eyes (nothing to start from)
  Eigen::Vector3d p_Hand{0, 0, 0};  ///< [m], hand frame
  int poses{0};                     ///< poses that saw it, in one eye or both
  int stereo_poses{0};              ///< of those, in both eyes
  int outliers{0};                  ///< image observations (one eye at one pose) left out
  double rms_px{0.0};  ///< reprojection RMS of the kept observations (per image coordinate)
  /// RMS distance of the per-pose triangulations (in the hand frame) from p_Hand [m]: how much
  /// one pose alone would have told.
  double spread_m{0.0};
};

/// One estimate per marker of the dataset's header, in its order. The eyes are placed at each
/// row's head posture (a version-2 dataset) or the header's, with the header's torso and
/// cameras (the first camera's intrinsics for both eyes, as the rig does). The held joint's
/// position completes the arm.
std::vector<MarkerEstimate> EstimateHandMarkers(const BabblingDataset& dataset,
                                                const kinematics::IcubKinematics& kinematics,
                                                const MarkerCalibrationOptions& options = {});

}  // namespace cubreach::control
