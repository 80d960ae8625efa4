#pragma once

/// @file
/// Publishes stereo pairs on the ROS 2 graph as two sensor_msgs/Image topics
/// (`<prefix>/left/image_raw`, `<prefix>/right/image_raw`), as a ROS camera driver does, so
/// that any ROS 2 tool (rviz, Foxglove, `ros2 topic hz`) and the `dds` camera backend
/// (dds_stereo_camera.h) on another computer can take them. The simulator's eyes go out
/// this way (`cubreach sim --dds`).

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dds/dds_config.h"
#include "dds/participant.h"
#include "hal/stereo_camera.h"
#include "rt/clock.h"

namespace cubreach::dds_camera {

/// The ROS topic of `eye`'s images under `prefix`: "<prefix>/left/image_raw" (no doubled
/// slash; an empty prefix gives "left/image_raw").
std::string ImageTopic(std::string_view prefix, hal::Eye eye);

struct DdsFramePublisherOptions {
  /// The topics are `<prefix>/left/image_raw` and `<prefix>/right/image_raw`.
  std::string topic_prefix{"cubreach"};
  /// header.frame_id of each eye's images (the TF frames of the optical centres).
  std::string left_frame_id{"left_camera"};
  std::string right_frame_id{"right_camera"};
  /// Pairs per second at most (0: every pair); images are large, the network is shared.
  double max_rate_hz{30.0};
};

/// Not copyable. Publish from one thread at a time (a rendering or vision thread: it
/// converts and serialises the images, never for the real-time loop).
class DdsFramePublisher {
 public:
  /// Writers on `participant` (shared: the process's other DDS users may use it too), best
  /// effort, keep-last 1 (dds::kImageQos): a late image is worth nothing. Throws
  /// dds::DdsError; std::invalid_argument for a bad prefix or rate.
  DdsFramePublisher(std::shared_ptr<dds::Participant> participant,
                    const DdsFramePublisherOptions& options = {});
  /// Writers on `participant`, which must outlive this object (the daemon's, made by its
  /// main for every DDS user).
  DdsFramePublisher(const dds::Participant& participant,
                    const DdsFramePublisherOptions& options = {});
  /// Joins the domain `transport` names with a participant of its own.
  explicit DdsFramePublisher(const dds::DdsTransport& transport,
                             const DdsFramePublisherOptions& options = {});
  DdsFramePublisher(const DdsFramePublisher&) = delete;
  DdsFramePublisher& operator=(const DdsFramePublisher&) = delete;
  ~DdsFramePublisher();

  /// Publishes both images of `frame` (8-bit BGR, CV_8UC3, else std::invalid_argument) as
  /// "rgb8", step 3·width, stamped with each eye's capture time on the wall clock (ROS stamps
  /// are wall-clock times): capture time + `to_wall_ns`, by default rt::RealtimeOffsetNanos()
  /// for captures on CLOCK_MONOTONIC; a capture on another clock (the `sim` backend's) passes
  /// that clock's offset. Returns false when the pair is skipped for the rate limit.
  bool Publish(const hal::StereoFrame& frame, std::int64_t to_wall_ns = rt::RealtimeOffsetNanos());

  std::uint64_t published() const { return published_.load(std::memory_order_relaxed); }
  std::uint64_t skipped() const { return skipped_.load(std::memory_order_relaxed); }
  /// Writes Cyclone refused (the first is logged).
  std::uint64_t failed() const { return failed_.load(std::memory_order_relaxed); }
  /// Readers matched by the left writer now.
  std::uint32_t matched() const;
  /// The DDS topic names, e.g. "rt/cubreach/left/image_raw".
  const std::string& topic_name(hal::Eye eye) const;

 private:
  bool Write(hal::Eye eye, const cv::Mat& bgr, std::int64_t stamp_ns);

  std::shared_ptr<dds::Participant> owned_;  // null when the participant is the caller's
  const dds::Participant* participant_;
  DdsFramePublisherOptions options_;
  std::unique_ptr<dds::Endpoint> writers_[2];
  std::vector<std::uint8_t> rgb_[2];  // reused conversion buffers
  std::int64_t period_ns_{0};
  std::int64_t next_due_ns_{0};
  std::atomic<std::uint64_t> published_{0}, skipped_{0}, failed_{0};
};

}  // namespace cubreach::dds_camera
