#pragma once

/// @file
/// The `opencv` camera backend: the two eyes as two cv::VideoCapture sources. On the robot PC
/// they are V4L2 devices (`/dev/video0`, `/dev/video1`); any source OpenCV opens works the
/// same way (a video file, an image sequence `dir/%06d_left.png`, a GStreamer pipeline).

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/videoio.hpp>

#include "core/config_schema.h"
#include "hal/stereo_camera.h"

namespace cubreach::cv_camera {

/// The OpenCV capture API a source is opened with.
enum class CaptureApi { kAny, kV4l2, kImages, kFfmpeg, kGstreamer };

/// Options of the `opencv` backend (`cameras: {backend: opencv, options: {...}}`).
struct OpencvCameraOptions {
  /// Each eye's source: a device path, a device number, or anything cv::VideoCapture opens.
  std::string left{"/dev/video0"};
  std::string right{"/dev/video1"};
  CaptureApi api{CaptureApi::kV4l2};
  /// Asked of the devices (0: their default); the images then say what they gave.
  int width{320};
  int height{240};
  double fps{30.0};
  std::string fourcc;  ///< e.g. "MJPG" (empty: the device's default)
  /// OpenCV calibration files of the eyes (may be one stereo file for both); empty: the
  /// iCub's nominal intrinsics scaled to the images (cv_camera/calibration.h).
  std::filesystem::path left_calibration;
  std::filesystem::path right_calibration;
  /// After a failure the sources are opened again at most this often [s].
  double reopen_period_s{1.0};
};

/// Not copyable. Grab from one thread at a time.
class OpencvStereoCamera final : public hal::StereoCamera {
 public:
  /// Opens both sources and reads one pair (its sizes set the intrinsics). std::runtime_error
  /// naming the source when it does not open or gives no image, and naming the file when a
  /// calibration cannot be used.
  explicit OpencvStereoCamera(const OpencvCameraOptions& options);

  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override;

  /// Grabs both eyes first, then decodes them, so that their capture instants are as close
  /// as the devices allow; each is stamped with CLOCK_MONOTONIC when its grab returned.
  /// `timeout_ns` is not enforced: a V4L2 read blocks for as long as the driver's own
  /// timeout when a device stops. kFault when an eye gives no image or an image of another
  /// size (last_error() says which); the sources are then released and opened again at the
  /// next Grab after reopen_period_s.
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override;

  /// Why the last Grab faulted (empty after a good one).
  std::string last_error() const override { return error_; }

 private:
  /// Opens both sources; false with error_ set when one does not open.
  bool Open();
  void Release();

  OpencvCameraOptions options_;
  std::array<cv::VideoCapture, 2> captures_;
  std::array<hal::CameraIntrinsics, 2> intrinsics_;
  std::uint64_t sequence_{0};
  std::int64_t next_open_ns_{0};
  std::string error_;
};

/// Registers the backends "opencv" and "files" with hal::Cameras().
void RegisterBackends();

}  // namespace cubreach::cv_camera

namespace cubreach::config {
template <>
struct EnumNames<cv_camera::CaptureApi> {
  static constexpr std::array<std::pair<cv_camera::CaptureApi, std::string_view>, 5> kNames{{
      {cv_camera::CaptureApi::kAny, "any"},
      {cv_camera::CaptureApi::kV4l2, "v4l2"},
      {cv_camera::CaptureApi::kImages, "images"},
      {cv_camera::CaptureApi::kFfmpeg, "ffmpeg"},
      {cv_camera::CaptureApi::kGstreamer, "gstreamer"},
  }};
};
template <>
struct Schema<cv_camera::OpencvCameraOptions> {
  static void Describe(Fields<cv_camera::OpencvCameraOptions>* f);
};
}  // namespace cubreach::config
