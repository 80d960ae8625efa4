#pragma once

/// @file
/// The `files` camera backend: stereo pairs recorded as PNG files (`cubreach sim --record`,
/// `cubreach camera grab --save`) given back as a hal::StereoCamera at a fixed rate, for
/// bring-up and tests without cameras.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "hal/stereo_camera.h"

namespace cubreach::cv_camera {

/// Options of the `files` backend (`cameras: {backend: files, options: {...}}`).
struct FilesCameraOptions {
  /// Folder of `NAME_left.png` and `NAME_right.png` pairs, replayed in the order of NAME; a
  /// `cubreach sim --record` folder (its pairs in `frames/`) is taken too.
  std::filesystem::path dir;
  double rate_hz{30.0};  ///< pairs per second
  bool loop{false};      ///< start again after the last pair (else: kFault, "ended")
  /// OpenCV calibration files of the eyes (may be one stereo file for both); empty: the
  /// iCub's nominal intrinsics scaled to the images (cv_camera/calibration.h).
  std::filesystem::path left_calibration;
  std::filesystem::path right_calibration;
};

/// Not copyable. Grab from one thread at a time.
class FilesStereoCamera final : public hal::StereoCamera {
 public:
  /// Lists the pairs and reads the first (its size sets the intrinsics). std::runtime_error
  /// naming the folder or file when there is no pair, a left image has no right one, the
  /// first pair cannot be read, or a calibration cannot be used.
  explicit FilesStereoCamera(const FilesCameraOptions& options);

  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override;

  /// The next pair, when it is due (one every 1/rate_hz s), stamped with CLOCK_MONOTONIC at
  /// delivery. kTimeout when it is not due within `timeout_ns`. kFault when the recording
  /// ended (without `loop`), or for a pair that cannot be read or has another size than the
  /// first: that pair is counted (bad_pairs()) and skipped, and last_error() names its file.
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override;

  /// Why the last Grab faulted (empty after a good one).
  std::string last_error() const override { return error_; }
  std::size_t num_pairs() const { return pairs_.size(); }
  std::uint64_t bad_pairs() const { return bad_pairs_; }

 private:
  struct PairFiles {
    std::filesystem::path left, right;
  };
  /// Reads pair `index` into `frame`'s images (of the eyes' sizes when `check_size`); false
  /// with error_ set when it cannot.
  bool Read(std::size_t index, bool check_size, hal::StereoFrame* frame);

  FilesCameraOptions options_;
  std::vector<PairFiles> pairs_;
  hal::CameraIntrinsics left_, right_;
  std::size_t next_{0};
  std::uint64_t sequence_{0};
  std::uint64_t bad_pairs_{0};
  std::int64_t period_ns_{0};
  std::int64_t next_due_ns_{0};
  std::string error_;
};

}  // namespace cubreach::cv_camera

namespace cubreach::config {
template <>
struct Schema<cv_camera::FilesCameraOptions> {
  static void Describe(Fields<cv_camera::FilesCameraOptions>* f);
};
}  // namespace cubreach::config
