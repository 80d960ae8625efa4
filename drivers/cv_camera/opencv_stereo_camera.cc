#include "drivers/cv_camera/opencv_stereo_camera.h"

#include <algorithm>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "drivers/cv_camera/calibration.h"
#include "drivers/cv_camera/files_stereo_camera.h"
#include "hal/backend_registry.h"
#include "rt/clock.h"

namespace cubreach::cv_camera {

namespace {

int ApiOf(CaptureApi api) {
  switch (api) {
    case CaptureApi::kV4l2:
      return cv::CAP_V4L2;
    case CaptureApi::kImages:
      return cv::CAP_IMAGES;
    case CaptureApi::kFfmpeg:
      return cv::CAP_FFMPEG;
    case CaptureApi::kGstreamer:
      return cv::CAP_GSTREAMER;
    case CaptureApi::kAny:
      break;
  }
  return cv::CAP_ANY;
}

bool IsDeviceNumber(const std::string& s) {
  return !s.empty() && s.size() < 4 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

constexpr const char* kEyeNames[2] = {"left", "right"};

}  // namespace

OpencvStereoCamera::OpencvStereoCamera(const OpencvCameraOptions& options) : options_(options) {
  if (!Open()) throw std::runtime_error("opencv camera: " + error_);
  cv::Mat first[2];
  for (int eye = 0; eye < 2; ++eye) {
    if (!captures_[eye].read(first[eye]) || first[eye].empty()) {
      const std::string& source = eye == 0 ? options.left : options.right;
      throw std::runtime_error(fmt::format(
          "opencv camera: the {} eye ({}) opened but gave no image", kEyeNames[eye], source));
    }
  }
  intrinsics_[0] = EyeIntrinsics(options.left_calibration, hal::Eye::kLeft, first[0].size());
  intrinsics_[1] = EyeIntrinsics(options.right_calibration, hal::Eye::kRight, first[1].size());
}

bool OpencvStereoCamera::Open() {
  for (int eye = 0; eye < 2; ++eye) {
    const std::string& source = eye == 0 ? options_.left : options_.right;
    cv::VideoCapture& capture = captures_[eye];
    const int api = ApiOf(options_.api);
    const bool opened =
        IsDeviceNumber(source) ? capture.open(std::stoi(source), api) : capture.open(source, api);
    if (!opened || !capture.isOpened()) {
      error_ = fmt::format("the {} eye's source {} does not open", kEyeNames[eye], source);
      Release();
      return false;
    }
    if (options_.fourcc.size() == 4) {
      const std::string& c = options_.fourcc;
      capture.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc(c[0], c[1], c[2], c[3]));
    }
    if (options_.width > 0) capture.set(cv::CAP_PROP_FRAME_WIDTH, options_.width);
    if (options_.height > 0) capture.set(cv::CAP_PROP_FRAME_HEIGHT, options_.height);
    if (options_.fps > 0) capture.set(cv::CAP_PROP_FPS, options_.fps);
    capture.set(cv::CAP_PROP_BUFFERSIZE, 1);  // the newest frame, not a queue of old ones
  }
  return true;
}

void OpencvStereoCamera::Release() {
  for (cv::VideoCapture& capture : captures_) capture.release();
}

hal::CameraIntrinsics OpencvStereoCamera::intrinsics(hal::Eye eye) const {
  return intrinsics_[static_cast<int>(eye)];
}

hal::Status OpencvStereoCamera::Grab(hal::StereoFrame* frame, std::int64_t /*timeout_ns*/) {
  if (!captures_[0].isOpened() || !captures_[1].isOpened()) {
    const std::int64_t now = rt::MonotonicNanos();
    if (now < next_open_ns_) return hal::Status::kFault;  // error_ still says why
    next_open_ns_ = now + static_cast<std::int64_t>(options_.reopen_period_s * 1e9);
    if (!Open()) return hal::Status::kFault;
  }
  std::int64_t stamps[2] = {0, 0};
  const auto fail = [&](int eye, std::string_view what) {
    error_ = fmt::format("the {} eye ({}) {}", kEyeNames[eye],
                         eye == 0 ? options_.left : options_.right, what);
    Release();
    next_open_ns_ =
        rt::MonotonicNanos() + static_cast<std::int64_t>(options_.reopen_period_s * 1e9);
    return hal::Status::kFault;
  };
  for (int eye = 0; eye < 2; ++eye) {
    if (!captures_[eye].grab()) return fail(eye, "gave no frame (ended, stopped or unplugged)");
    stamps[eye] = rt::MonotonicNanos();
  }
  cv::Mat* images[2] = {&frame->left, &frame->right};
  for (int eye = 0; eye < 2; ++eye) {
    if (!captures_[eye].retrieve(*images[eye]) || images[eye]->empty()) {
      return fail(eye, "gave a frame that does not decode");
    }
    const hal::CameraIntrinsics& k = intrinsics_[eye];
    if (images[eye]->cols != k.width || images[eye]->rows != k.height ||
        images[eye]->type() != CV_8UC3) {
      return fail(eye,
                  fmt::format("gave a {}x{} image of type {}, not {}x{} BGR", images[eye]->cols,
                              images[eye]->rows, images[eye]->type(), k.width, k.height));
    }
  }
  sequence_ = std::max(sequence_, frame->sequence) + 1;
  frame->sequence = sequence_;
  frame->left_capture_ns = stamps[0];
  frame->right_capture_ns = stamps[1];
  error_.clear();
  return hal::Status::kOk;
}

void RegisterBackends() {
  hal::Cameras().Register(hal::MakeEntry<hal::StereoCamera, OpencvCameraOptions>(
      "opencv", "The eyes as two OpenCV video sources (V4L2 devices on the robot PC)",
      [](const OpencvCameraOptions& options) -> std::unique_ptr<hal::StereoCamera> {
        return std::make_unique<OpencvStereoCamera>(options);
      }));
  hal::Cameras().Register(hal::MakeEntry<hal::StereoCamera, FilesCameraOptions>(
      "files", "Stereo pairs recorded as PNG files, replayed at a rate",
      [](const FilesCameraOptions& options) -> std::unique_ptr<hal::StereoCamera> {
        return std::make_unique<FilesStereoCamera>(options);
      }));
}

}  // namespace cubreach::cv_camera

namespace cubreach::config {
void Schema<cv_camera::OpencvCameraOptions>::Describe(Fields<cv_camera::OpencvCameraOptions>* f) {
  using O = cv_camera::OpencvCameraOptions;
  f->Add("left", &O::left, "Left eye: device path, device number, or any OpenCV video source",
         NonEmpty{});
  f->Add("right", &O::right, "Right eye: as left", NonEmpty{});
  f->Add("api", &O::api, "OpenCV capture API: v4l2, images, ffmpeg, gstreamer or any");
  f->Add("width", &O::width, "Image width asked of the devices (0: their default)", Range{0, 4096});
  f->Add("height", &O::height, "Image height asked of the devices (0: their default)",
         Range{0, 4096});
  f->Add("fps", &O::fps, "Frame rate asked of the devices (0: their default)", Range{0.0, 1000.0});
  f->Add("fourcc", &O::fourcc, "Pixel format asked of the devices, e.g. MJPG (empty: default)",
         [](const std::string& s) -> std::optional<std::string> {
           if (s.empty() || s.size() == 4) return std::nullopt;
           return "must be four characters or empty";
         });
  f->Add("left_calibration", &O::left_calibration,
         "OpenCV calibration file of the left eye (empty: iCub's nominal intrinsics)");
  f->Add("right_calibration", &O::right_calibration,
         "OpenCV calibration file of the right eye (may be the left's stereo file)");
  f->Add("reopen_period_s", &O::reopen_period_s,
         "After a failure, open again at most this often [s]", Range{0.05, 600.0});
}
}  // namespace cubreach::config
