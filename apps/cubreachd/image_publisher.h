#pragma once

/// @file
/// cubreachd's image topics (`dds.topics: [..., images]`, off by default): the pairs its vision
/// thread grabs, as `cubreach/left/image_raw` and `cubreach/right/image_raw` (sensor_msgs/Image,
/// rgb8; drivers/dds_camera), at most `dds.images_rate_hz`, so that a laptop sees what the
/// robot sees. The vision thread only copies a due pair into a one-pair mailbox; a thread of
/// its own (`cubreachd-img`) converts and writes it. Nothing of this runs in the real-time loop.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/vision_worker.h"
#include "dds/participant.h"
#include "drivers/dds_camera/dds_frame_publisher.h"

namespace cubreach::daemon {

class DdsImagePublisher final : public FrameSink {
 public:
  /// Writers on `participant` (which must outlive this object); `robot_now_ns` reads the clock
  /// the pairs' capture times are on (hal::Robot::now_ns), so that their stamps are on the wall
  /// clock whatever that clock is. Throws dds::DdsError.
  DdsImagePublisher(const dds::Participant& participant, double max_rate_hz,
                    std::function<std::int64_t()> robot_now_ns);
  ~DdsImagePublisher() override;
  DdsImagePublisher(const DdsImagePublisher&) = delete;
  DdsImagePublisher& operator=(const DdsImagePublisher&) = delete;

  /// Starts and stops the writing thread (Stop also at destruction).
  void Start();
  void Stop();

  /// The vision thread: a pair due by the rate is copied into the mailbox (replacing one not
  /// written yet, counted); others are skipped.
  void Offer(const hal::StereoFrame& frame) override;

  /// {"topics": [left, right], "offered", "published", "replaced", "failed", "matched"}
  nlohmann::json Status() const;

 private:
  void Run();

  dds_camera::DdsFramePublisher publisher_;
  std::int64_t period_ns_;
  std::int64_t next_due_ns_{0};  // the vision thread's
  std::mutex mutex_;
  std::condition_variable wake_;
  std::function<std::int64_t()> robot_now_ns_;
  hal::StereoFrame pending_;            // under mutex_
  std::int64_t pending_to_wall_ns_{0};  // under mutex_: the robot's clock → the wall clock
  bool has_pending_{false};             // under mutex_
  bool stop_{false};                    // under mutex_
  std::thread thread_;
  std::atomic<std::uint64_t> offered_{0}, replaced_{0};
};

}  // namespace cubreach::daemon
