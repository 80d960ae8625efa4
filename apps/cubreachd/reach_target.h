#pragma once

/// @file
/// `reach pose FILE`: the target pose of the five hand markers (D3.5 Fig. 8–9), from a YAML
/// file given either as twenty image coordinates at the fixed head pose or as a posture of
/// the six modelled joints.
///
///   # either
///   left:  [[u, v], [u, v], [u, v], [u, v], [u, v]]   # [px], vision.objects' marker order
///   right: [[u, v], [u, v], [u, v], [u, v], [u, v]]
///   # or
///   joints_deg: [q0, q1, q2, q3, q4, q5]              # inside the babbling box
///   show: true                                        # the default
///
/// A posture is shown (D3.5 Fig. 8: the targets are the hand's own features at the end of the
/// reach): the arm goes there first, the targets are the markers as the eyes see them there
/// (the estimator's features, bias-corrected by those frames), and the servo then reaches them
/// from its start. With `show: false` the targets are the model's prediction at the posture,
/// without going there; a learnt model's error then leaves the twenty points a little
/// inconsistent with any posture, and the servo stalls short of them.
///
/// A file error names the file, line and key (config::ConfigError).

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <vector>

#include "control/controller.h"
#include "control/feature_model.h"
#include "core/config_schema.h"
#include "hal/stereo_camera.h"

namespace cubreach::daemon {

/// The file's contents, as loaded (exactly one of the two forms).
struct PoseTargetFile {
  std::optional<std::vector<std::array<double, 2>>> left;
  std::optional<std::vector<std::array<double, 2>>> right;
  std::optional<std::array<double, control::kNumModelJoints>> joints_deg;
  std::optional<bool> show;  ///< joints_deg only; absent: true

  /// Whether the posture is shown first (see the file comment).
  bool shown() const { return joints_deg.has_value() && show.value_or(true); }
};

/// The largest pose file `reach pose` reads (a pose file is a few hundred bytes).
inline constexpr std::size_t kMaxPoseFileBytes = 64u << 10;

/// Loads a pose file (cubreach's own tools and tests; the daemon uses the one below).
PoseTargetFile LoadPoseTargetFile(const std::filesystem::path& file);

/// Loads the pose file a request names, beneath `targets_dir` only (files::
/// ReadRegularFileBeneath: no link followed, no device, FIFO or directory, at most
/// kMaxPoseFileBytes). `resolved` receives the file's path for messages. Errors name the file,
/// line and key; a refused name says why, never what the file holds.
PoseTargetFile LoadRequestedPoseFile(const std::filesystem::path& targets_dir,
                                     const std::filesystem::path& name,
                                     std::filesystem::path* resolved);

/// The twenty target features of a file given as image points; std::runtime_error naming the
/// file, eye and point when a point is outside its image.
control::FeatureVector PoseFeaturesFromPoints(const std::filesystem::path& file,
                                              const PoseTargetFile& target,
                                              const hal::CameraIntrinsics& left,
                                              const hal::CameraIntrinsics& right);

/// The joints of a file given as a posture [rad]; std::runtime_error naming the file and the
/// joint when one is outside the box [box_min, box_max] [rad] the model was babbled in.
control::JointVector PoseJoints(const std::filesystem::path& file, const PoseTargetFile& target,
                                const control::JointVector& box_min,
                                const control::JointVector& box_max);

}  // namespace cubreach::daemon

namespace cubreach::config {
template <>
struct Schema<daemon::PoseTargetFile> {
  static void Describe(Fields<daemon::PoseTargetFile>* f);
};
}  // namespace cubreach::config
