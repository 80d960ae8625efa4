#pragma once

/// @file
/// One forward model for every head posture. The networks predict the hand markers' image
/// coordinates in a reference view (the eyes at one head posture: the model's setup.head_rad),
/// and the eyes' known kinematics carry a point seen in one view to any other: triangulate it
/// in the first, project it into the second (D3.5 triangulates the ball that way, from the head
/// and neck encoders). Training carries each observation from the head posture it was taken at
/// into the reference view; Predict carries the networks' output from the reference view into
/// the current one, with the Jacobian by the chain rule.
///
/// Why not the head joints as network inputs: six more inputs multiply the rules the clustering
/// needs and the poses babbling must visit, for a map the kinematics give exactly;
/// docs/forward-model.md has the measurement.

#include <Eigen/Core>

#include "control/gaze/stereo_rig.h"

namespace cubreach::control {

/// (u_L, v_L, u_R, v_R) of one point [px].
using StereoFeatures = Eigen::Vector4d;

/// Carries the image coordinates `from_features` of one point, seen by the eyes `from`, into
/// the eyes `to`: the point is triangulated in `from` (least squares over the four
/// coordinates) and projected into `to`. When `d_to_d_from` is given it is ∂s_to/∂s_from
/// (4 × 4, rank 3: the two views agree on a point only up to the epipolar constraint), the
/// projection Jacobian of `to` times the least-squares inverse of `from`'s. Returns false (and
/// leaves the outputs alone) when the point cannot be triangulated or lands behind an eye of
/// `to`. Real-time safe.
bool TransferView(const StereoRig& from, const StereoRig& to, const StereoFeatures& from_features,
                  StereoFeatures* to_features, Eigen::Matrix4d* d_to_d_from = nullptr);

}  // namespace cubreach::control
