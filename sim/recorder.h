#pragma once

/// @file
/// Writing what the simulator saw: stereo frames as PNG files and their ground truth as JSON
/// lines (`cubreach sim --record DIR`), and composite pictures of the scene
/// (`cubreach sim --snapshot OUT.png`). Every file is written atomically; the truth file is
/// appended durably, one line per frame, so an interrupted run keeps every earlier frame.

#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

#include "hal/stereo_camera.h"
#include "sim/scene.h"
#include "sim/simulation.h"

namespace cubreach::sim {

/// One JSON object (a single line) with the truth of a frame: time, joints, camera poses, the
/// ball and every marker in the world and in both eyes.
std::string GroundTruthToJson(const GroundTruth& truth, std::uint64_t sequence);

/// Writes an image as PNG atomically (std::system_error / std::runtime_error naming the path).
void WritePngAtomically(const std::filesystem::path& path, const cv::Mat& image);

/// The world view on top and both eyes side by side below it (eyes scaled to half the world
/// view's width each), with a one-pixel separator.
cv::Mat ComposeSnapshot(const Snapshot& snapshot);

/// Records frames into a folder: `DIR/meta.json` (intrinsics, rate, markers, scenario name),
/// `DIR/frames/NNNNNN_left.png` and `_right.png`, and `DIR/truth.jsonl`. Not copyable.
class Recorder {
 public:
  /// Creates the folder (refuses one that already holds a recording).
  Recorder(const std::filesystem::path& dir, const Simulation& simulation);
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void Record(const hal::StereoFrame& frame, const GroundTruth& truth);
  std::uint64_t frames() const { return frames_; }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  std::uint64_t frames_{0};
};

}  // namespace cubreach::sim
