#include "drivers/cv_camera/files_stereo_camera.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <system_error>
#include <thread>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "drivers/cv_camera/calibration.h"
#include "rt/clock.h"

namespace cubreach::cv_camera {

namespace fs = std::filesystem;

namespace {

constexpr std::string_view kLeftSuffix = "_left.png";

std::vector<fs::path> LeftImagesIn(const fs::path& dir) {
  std::vector<fs::path> lefts;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() > kLeftSuffix.size() && name.ends_with(kLeftSuffix)) {
      lefts.push_back(it->path());
    }
  }
  if (ec) throw std::runtime_error(fmt::format("files camera: {}: {}", dir.string(), ec.message()));
  std::sort(lefts.begin(), lefts.end());
  return lefts;
}

}  // namespace

FilesStereoCamera::FilesStereoCamera(const FilesCameraOptions& options) : options_(options) {
  if (!(options.rate_hz > 0.0)) throw std::invalid_argument("files camera: rate_hz must be > 0");
  if (!fs::is_directory(options.dir)) {
    throw std::runtime_error(fmt::format("files camera: {} is not a folder", options.dir.string()));
  }
  fs::path dir = options.dir;
  std::vector<fs::path> lefts = LeftImagesIn(dir);
  if (lefts.empty() && fs::is_directory(dir / "frames")) {  // a `cubreach sim --record` folder
    dir /= "frames";
    lefts = LeftImagesIn(dir);
  }
  if (lefts.empty()) {
    throw std::runtime_error(
        fmt::format("files camera: no NAME_left.png in {}", options.dir.string()));
  }
  for (const fs::path& left : lefts) {
    const std::string name = left.filename().string();
    fs::path right =
        left.parent_path() / (name.substr(0, name.size() - kLeftSuffix.size()) + "_right.png");
    if (!fs::exists(right)) {
      throw std::runtime_error(
          fmt::format("files camera: {} has no {}", left.string(), right.filename().string()));
    }
    pairs_.push_back({left, std::move(right)});
  }
  hal::StereoFrame first;
  if (!Read(0, /*check_size=*/false, &first)) throw std::runtime_error("files camera: " + error_);
  left_ = EyeIntrinsics(options.left_calibration, hal::Eye::kLeft, first.left.size());
  right_ = EyeIntrinsics(options.right_calibration, hal::Eye::kRight, first.right.size());
  period_ns_ = static_cast<std::int64_t>(1e9 / options.rate_hz);
}

hal::CameraIntrinsics FilesStereoCamera::intrinsics(hal::Eye eye) const {
  return eye == hal::Eye::kLeft ? left_ : right_;
}

bool FilesStereoCamera::Read(std::size_t index, bool check_size, hal::StereoFrame* frame) {
  const PairFiles& pair = pairs_[index];
  cv::Mat images[2];
  const fs::path* paths[2] = {&pair.left, &pair.right};
  const hal::CameraIntrinsics* eyes[2] = {&left_, &right_};
  for (int i = 0; i < 2; ++i) {
    images[i] = cv::imread(paths[i]->string(), cv::IMREAD_COLOR);
    if (images[i].empty()) {
      error_ = fmt::format("{} cannot be read as an image", paths[i]->string());
      return false;
    }
    if (check_size && (images[i].cols != eyes[i]->width || images[i].rows != eyes[i]->height)) {
      error_ = fmt::format("{} is {}x{}, the recording's first pair {}x{}", paths[i]->string(),
                           images[i].cols, images[i].rows, eyes[i]->width, eyes[i]->height);
      return false;
    }
  }
  frame->left = std::move(images[0]);
  frame->right = std::move(images[1]);
  return true;
}

hal::Status FilesStereoCamera::Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) {
  if (next_ >= pairs_.size()) {
    if (!options_.loop) {
      error_ = fmt::format("the recording in {} ended after {} pairs", options_.dir.string(),
                           pairs_.size());
      return hal::Status::kFault;
    }
    next_ = 0;
  }
  const std::int64_t now = rt::MonotonicNanos();
  const std::int64_t due = std::max(now, next_due_ns_);
  if (due - now > std::max<std::int64_t>(timeout_ns, 0)) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::max<std::int64_t>(timeout_ns, 0)));
    return hal::Status::kTimeout;
  }
  std::this_thread::sleep_for(std::chrono::nanoseconds(due - now));
  next_due_ns_ = due + period_ns_;
  const std::size_t index = next_++;
  if (!Read(index, /*check_size=*/true, frame)) {
    ++bad_pairs_;
    return hal::Status::kFault;
  }
  // Sequences keep increasing over loops and skipped pairs, and past the caller's last one.
  sequence_ = std::max(sequence_, frame->sequence) + 1;
  frame->sequence = sequence_;
  frame->left_capture_ns = frame->right_capture_ns = rt::MonotonicNanos();
  error_.clear();
  return hal::Status::kOk;
}

}  // namespace cubreach::cv_camera

namespace cubreach::config {
void Schema<cv_camera::FilesCameraOptions>::Describe(Fields<cv_camera::FilesCameraOptions>* f) {
  using O = cv_camera::FilesCameraOptions;
  f->Add("dir", &O::dir,
         "Folder of NAME_left.png / NAME_right.png pairs (or a sim --record folder)", Required{});
  f->Add("rate_hz", &O::rate_hz, "Pairs per second", Range{0.1, 1000.0});
  f->Add("loop", &O::loop, "Start again after the last pair (else the cameras fail at the end)");
  f->Add("left_calibration", &O::left_calibration,
         "OpenCV calibration file of the left eye (empty: iCub's nominal intrinsics)");
  f->Add("right_calibration", &O::right_calibration,
         "OpenCV calibration file of the right eye (may be the left's stereo file)");
}
}  // namespace cubreach::config
