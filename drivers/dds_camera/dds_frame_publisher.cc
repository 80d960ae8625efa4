#include "drivers/dds_camera/dds_frame_publisher.h"

#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <opencv2/imgproc.hpp>

#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "rt/clock.h"

namespace cubreach::dds_camera {

std::string ImageTopic(std::string_view prefix, hal::Eye eye) {
  const std::string_view leaf = eye == hal::Eye::kLeft ? "left/image_raw" : "right/image_raw";
  // RosTopicName joins and cleans the slashes; its "rt/" is not part of a ROS name.
  return dds::RosTopicName(prefix, leaf).substr(3);
}

DdsFramePublisher::DdsFramePublisher(std::shared_ptr<dds::Participant> participant,
                                     const DdsFramePublisherOptions& options)
    : DdsFramePublisher(participant != nullptr
                            ? *participant
                            : throw std::invalid_argument("dds frame publisher: no participant"),
                        options) {
  owned_ = std::move(participant);
}

DdsFramePublisher::DdsFramePublisher(const dds::Participant& participant,
                                     const DdsFramePublisherOptions& options)
    : participant_(&participant), options_(options) {
  if (!(options.max_rate_hz >= 0.0)) {
    throw std::invalid_argument(
        fmt::format("dds frame publisher: max_rate_hz {} is negative", options.max_rate_hz));
  }
  period_ns_ = options.max_rate_hz > 0 ? static_cast<std::int64_t>(1e9 / options.max_rate_hz) : 0;
  (void)rt::RealtimeOffsetNanos();  // fixed before the first stamp
  for (hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    writers_[static_cast<int>(eye)] = std::make_unique<dds::Endpoint>(
        *participant_, dds::Endpoint::Kind::kWriter, ImageTopic(options.topic_prefix, eye),
        &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash, dds::kImageQos);
  }
}

DdsFramePublisher::DdsFramePublisher(const dds::DdsTransport& transport,
                                     const DdsFramePublisherOptions& options)
    : DdsFramePublisher(
          [&] {
            dds::DdsConfig config;
            static_cast<dds::DdsTransport&>(config) = transport;
            config.enabled = true;
            return std::make_shared<dds::Participant>(config);
          }(),
          options) {}

DdsFramePublisher::~DdsFramePublisher() = default;

std::uint32_t DdsFramePublisher::matched() const {
  return writers_[0]->matched();
}

const std::string& DdsFramePublisher::topic_name(hal::Eye eye) const {
  return writers_[static_cast<int>(eye)]->topic_name();
}

bool DdsFramePublisher::Publish(const hal::StereoFrame& frame, std::int64_t to_wall_ns) {
  for (const cv::Mat* image : {&frame.left, &frame.right}) {
    if (image->empty() || image->type() != CV_8UC3) {
      throw std::invalid_argument(
          fmt::format("dds frame publisher: images must be 8-bit BGR (CV_8UC3), not type {} {}x{}",
                      image->type(), image->cols, image->rows));
    }
  }
  if (period_ns_ > 0) {
    // At most max_rate_hz on average; a pair up to half a period early is taken, so that a
    // source at exactly the rate is not thinned by its jitter.
    const std::int64_t now = rt::MonotonicNanos();
    if (now < next_due_ns_ - period_ns_ / 2) {
      skipped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    next_due_ns_ = std::max(next_due_ns_, now - period_ns_) + period_ns_;
  }
  const bool left = Write(hal::Eye::kLeft, frame.left, frame.left_capture_ns + to_wall_ns);
  const bool right = Write(hal::Eye::kRight, frame.right, frame.right_capture_ns + to_wall_ns);
  if (left && right) published_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

bool DdsFramePublisher::Write(hal::Eye eye, const cv::Mat& bgr, std::int64_t stamp_ns) {
  const int e = static_cast<int>(eye);
  const auto width = static_cast<std::uint32_t>(bgr.cols);
  const auto height = static_cast<std::uint32_t>(bgr.rows);
  const std::uint32_t step = 3 * width;
  std::vector<std::uint8_t>& rgb = rgb_[e];
  rgb.resize(static_cast<std::size_t>(step) * height);
  cv::Mat out(bgr.rows, bgr.cols, CV_8UC3, rgb.data(), step);
  cv::cvtColor(bgr, out, cv::COLOR_BGR2RGB);  // into rgb: same size and type, no reallocation

  std::string& frame_id = e == 0 ? options_.left_frame_id : options_.right_frame_id;
  char encoding[] = "rgb8";
  const ros2::Time stamp = ros2::TimeFromNanos(stamp_ns);
  sensor_msgs_msg_dds__Image_ msg{};
  msg.header.stamp = {stamp.sec, stamp.nanosec};
  msg.header.frame_id = frame_id.data();
  msg.height = height;
  msg.width = width;
  msg.encoding = encoding;
  msg.is_bigendian = 0;
  msg.step = step;
  const auto bytes = static_cast<std::uint32_t>(rgb.size());
  msg.data = {bytes, bytes, rgb.data(), false};  // not owned: dds_write serialises it
  const dds_return_t code = writers_[e]->Write(&msg);
  if (code == DDS_RETCODE_OK) return true;
  if (failed_.fetch_add(1, std::memory_order_relaxed) == 0) {
    spdlog::warn("dds camera publisher: writing {}: {} (further failures are counted)",
                 writers_[e]->topic_name(), dds_strretcode(code));
  }
  return false;
}

}  // namespace cubreach::dds_camera
