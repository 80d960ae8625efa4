#include "drivers/dds_camera/dds_stereo_camera.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string_view>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "drivers/cv_camera/calibration.h"
#include "hal/backend_registry.h"
#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "rt/clock.h"

namespace cubreach::dds_camera {

namespace {
// Images kept per eye while waiting for their partner: a few frames at any camera rate.
constexpr std::size_t kQueueDepth = 8;
// Samples taken from a reader at once.
constexpr int kBatch = 8;
// The readers' history: the partner image may come a frame later.
constexpr dds::RosQos kReaderQos{false, 4};

enum RejectionKind { kBadEncoding = 0, kWrongSize = 1, kMalformed = 2 };

dds::DdsConfig ConfigOf(const dds::DdsTransport& transport) {
  dds::DdsConfig config;
  static_cast<dds::DdsTransport&>(config) = transport;
  config.enabled = true;
  return config;
}
}  // namespace

DdsStereoCamera::DdsStereoCamera(const DdsCameraOptions& options,
                                 std::shared_ptr<dds::Participant> participant)
    : options_(options),
      tolerance_ns_(static_cast<std::int64_t>(std::llround(options.pair_tolerance_s * 1e9))),
      participant_(std::move(participant)) {
  if (options.width <= 0 || options.height <= 0) {
    throw std::invalid_argument(
        fmt::format("dds camera: image size {}x{} is not positive", options.width, options.height));
  }
  if (!(options.pair_tolerance_s >= 0.0)) {
    throw std::invalid_argument("dds camera: pair_tolerance_s must not be negative");
  }
  const cv::Size size(options.width, options.height);
  intrinsics_[0] = cv_camera::EyeIntrinsics(options.left_calibration, hal::Eye::kLeft, size);
  intrinsics_[1] = cv_camera::EyeIntrinsics(options.right_calibration, hal::Eye::kRight, size);
  if (participant_ == nullptr) participant_ = std::make_shared<dds::Participant>(ConfigOf(options));
  (void)rt::RealtimeOffsetNanos();  // fixed before the first stamp is mapped
  waitset_ = dds_create_waitset(participant_->handle());
  if (waitset_ < 0) throw dds::DdsError("creating the camera's waitset", waitset_);
  for (hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    const int e = static_cast<int>(eye);
    readers_[e] = std::make_unique<dds::Endpoint>(
        *participant_, dds::Endpoint::Kind::kReader,
        eye == hal::Eye::kLeft ? options.left_topic : options.right_topic,
        &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash, kReaderQos);
    const dds_entity_t condition = dds_create_readcondition(readers_[e]->handle(), DDS_ANY_STATE);
    if (condition < 0) throw dds::DdsError("creating a read condition", condition);
    if (const dds_return_t rc = dds_waitset_attach(waitset_, condition, e); rc < 0) {
      throw dds::DdsError("attaching a read condition", rc);
    }
  }
}

DdsStereoCamera::~DdsStereoCamera() {
  readers_[0].reset();  // their read conditions go with them
  readers_[1].reset();
  if (waitset_ > 0) dds_delete(waitset_);
}

hal::CameraIntrinsics DdsStereoCamera::intrinsics(hal::Eye eye) const {
  return intrinsics_[static_cast<int>(eye)];
}

std::uint32_t DdsStereoCamera::matched(hal::Eye eye) const {
  return readers_[static_cast<int>(eye)]->matched();
}

DdsCameraCounters DdsStereoCamera::counters() const {
  DdsCameraCounters c;
  c.received = received_.load(std::memory_order_relaxed);
  c.pairs = pairs_.load(std::memory_order_relaxed);
  c.unpaired = unpaired_.load(std::memory_order_relaxed);
  c.bad_encoding = bad_encoding_.load(std::memory_order_relaxed);
  c.wrong_size = wrong_size_.load(std::memory_order_relaxed);
  c.malformed = malformed_.load(std::memory_order_relaxed);
  return c;
}

std::string DdsStereoCamera::last_rejection() const {
  std::lock_guard lock(rejection_mutex_);
  return last_rejection_;
}

void DdsStereoCamera::Reject(std::atomic<std::uint64_t>* counter, int kind,
                             const std::string& why) {
  counter->fetch_add(1, std::memory_order_relaxed);
  {
    std::lock_guard lock(rejection_mutex_);
    last_rejection_ = why;
  }
  if (!logged_[kind].exchange(true)) {
    spdlog::error("dds camera: {} (dropped; further ones are counted, not logged)", why);
  }
}

void DdsStereoCamera::Accept(hal::Eye eye, const void* sample) {
  const auto& msg = *static_cast<const sensor_msgs_msg_dds__Image_*>(sample);
  received_.fetch_add(1, std::memory_order_relaxed);
  const int e = static_cast<int>(eye);
  const std::string& topic = readers_[e]->topic_name();
  const std::string_view encoding = msg.encoding != nullptr ? msg.encoding : "";
  const bool rgb = encoding == "rgb8";
  if (!rgb && encoding != "bgr8") {
    Reject(&bad_encoding_, kBadEncoding,
           fmt::format("{}: encoding '{}' is neither rgb8 nor bgr8", topic, encoding));
    return;
  }
  if (msg.width != static_cast<std::uint32_t>(options_.width) ||
      msg.height != static_cast<std::uint32_t>(options_.height)) {
    Reject(&wrong_size_, kWrongSize,
           fmt::format("{}: a {}x{} image where the camera is {}x{}", topic, msg.width, msg.height,
                       options_.width, options_.height));
    return;
  }
  const std::uint64_t row = 3ull * msg.width;
  const std::uint64_t needed = static_cast<std::uint64_t>(msg.step) * msg.height;
  if (msg.step < row || msg.data._length < needed || msg.data._buffer == nullptr) {
    Reject(&malformed_, kMalformed,
           fmt::format("{}: step {} for width {} and {} bytes of data for {} rows (needs {})",
                       topic, msg.step, msg.width, msg.data._length, msg.height, needed));
    return;
  }
  Image image;
  image.stamp_ns = ros2::NanosOf(ros2::Time{msg.header.stamp.sec, msg.header.stamp.nanosec});
  const cv::Mat source(static_cast<int>(msg.height), static_cast<int>(msg.width), CV_8UC3,
                       msg.data._buffer, msg.step);
  if (rgb) {
    cv::cvtColor(source, image.bgr, cv::COLOR_RGB2BGR);
  } else {
    source.copyTo(image.bgr);
  }
  std::deque<Image>& queue = queue_[e];
  // Sorted by stamp: an image older than the newest queued one (reordered) goes in its place.
  auto at = std::upper_bound(queue.begin(), queue.end(), image.stamp_ns,
                             [](std::int64_t s, const Image& i) { return s < i.stamp_ns; });
  queue.insert(at, std::move(image));
  while (queue.size() > kQueueDepth) {
    queue.pop_front();
    unpaired_.fetch_add(1, std::memory_order_relaxed);
  }
}

void DdsStereoCamera::Drain() {
  for (hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    const dds_entity_t reader = readers_[static_cast<int>(eye)]->handle();
    while (true) {
      void* samples[kBatch] = {};  // null: Cyclone lends its own buffers
      dds_sample_info_t infos[kBatch];
      const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (infos[i].valid_data) Accept(eye, samples[i]);
      }
      dds_return_loan(reader, samples, n);
      if (n < kBatch) break;
    }
  }
}

bool DdsStereoCamera::TryPair(hal::StereoFrame* frame) {
  std::deque<Image>& left = queue_[0];
  std::deque<Image>& right = queue_[1];
  // The newest left image with a right one within the tolerance, both newer than the last
  // pair's.
  for (auto l = left.rbegin(); l != left.rend(); ++l) {
    if (l->stamp_ns <= last_left_ns_) break;
    auto best = right.end();
    std::int64_t best_gap = std::numeric_limits<std::int64_t>::max();
    for (auto r = right.begin(); r != right.end(); ++r) {
      if (r->stamp_ns <= last_right_ns_) continue;
      const std::int64_t gap = std::abs(r->stamp_ns - l->stamp_ns);
      if (gap < best_gap) {
        best_gap = gap;
        best = r;
      }
    }
    if (best == right.end() || best_gap > tolerance_ns_) continue;
    const std::int64_t offset = rt::RealtimeOffsetNanos();
    l->bgr.copyTo(frame->left);  // into the frame's own buffers when of that shape
    best->bgr.copyTo(frame->right);
    frame->left_capture_ns = l->stamp_ns - offset;
    frame->right_capture_ns = best->stamp_ns - offset;
    frame->sequence = ++sequence_;
    last_left_ns_ = l->stamp_ns;
    last_right_ns_ = best->stamp_ns;
    pairs_.fetch_add(1, std::memory_order_relaxed);
    // What is not newer than the pair can never be paired now.
    for (auto* queue : {&left, &right}) {
      const std::int64_t last = queue == &left ? last_left_ns_ : last_right_ns_;
      std::uint64_t gone = 0;
      while (!queue->empty() && queue->front().stamp_ns <= last) {
        gone += queue->front().stamp_ns < last ? 1 : 0;  // the paired ones are not "unpaired"
        queue->pop_front();
      }
      unpaired_.fetch_add(gone, std::memory_order_relaxed);
    }
    return true;
  }
  return false;
}

hal::Status DdsStereoCamera::Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) {
  const std::int64_t deadline = rt::MonotonicNanos() + std::max<std::int64_t>(timeout_ns, 0);
  while (true) {
    Drain();
    if (TryPair(frame)) return hal::Status::kOk;
    const std::int64_t left = deadline - rt::MonotonicNanos();
    if (left <= 0) return hal::Status::kTimeout;
    (void)dds_waitset_wait(waitset_, nullptr, 0, left);
  }
}

void RegisterBackend() {
  hal::Cameras().Register(hal::MakeEntry<hal::StereoCamera, DdsCameraOptions>(
      "dds",
      "Stereo pairs from two sensor_msgs/Image topics on the ROS 2 graph (Cyclone DDS), "
      "paired by stamp: e.g. cubreach sim --dds, or the head's computer",
      [](const DdsCameraOptions& options) -> std::unique_ptr<hal::StereoCamera> {
        return std::make_unique<DdsStereoCamera>(options);
      }));
}

}  // namespace cubreach::dds_camera

namespace cubreach::config {
void Schema<dds_camera::DdsCameraOptions>::Describe(Fields<dds_camera::DdsCameraOptions>* f) {
  using O = dds_camera::DdsCameraOptions;
  f->Include<dds::DdsTransport>();
  const auto topic_check = [](const std::string& v) -> std::optional<std::string> {
    if (v.empty()) return "must not be empty";
    const bool ok = std::all_of(v.begin(), v.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
             c == '_' || c == '/';
    });
    if (!ok) return "a ROS topic name: letters, digits, '_' and '/' only";
    return std::nullopt;
  };
  f->Add("left_topic", &O::left_topic, "ROS topic of the left eye's sensor_msgs/Image (rgb8, bgr8)",
         topic_check);
  f->Add("right_topic", &O::right_topic, "ROS topic of the right eye's images", topic_check);
  f->Add("pair_tolerance_s", &O::pair_tolerance_s,
         "A left and a right image whose stamps differ by at most this are one pair [s]",
         Range{0.0, 1.0});
  f->Add("width", &O::width, "Image width; images of another size are refused", Range{1, 8192});
  f->Add("height", &O::height, "Image height; images of another size are refused", Range{1, 8192});
  f->Add("left_calibration", &O::left_calibration,
         "OpenCV calibration file of the left eye (empty: iCub's nominal intrinsics)");
  f->Add("right_calibration", &O::right_calibration,
         "OpenCV calibration file of the right eye (may be the same stereo file)");
  f->Validate([](const O& o) -> std::optional<Problem> {
    if (o.left_topic == o.right_topic) return Problem{"right_topic", "is the left_topic"};
    return std::nullopt;
  });
}
}  // namespace cubreach::config
