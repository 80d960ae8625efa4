#pragma once

/// @file
/// The `dds` camera backend: a hal::StereoCamera whose eyes are two sensor_msgs/Image topics
/// on the ROS 2 graph, paired by their stamps. The cameras are then served by another
/// computer (the iCub's head, `cubreach sim --dds`, any ROS 2 camera driver publishing rgb8
/// or bgr8) while the vision runs on the robot PC.

#include <atomic>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include <opencv2/core/mat.hpp>

#include "core/config_schema.h"
#include "dds/dds_config.h"
#include "dds/participant.h"
#include "hal/stereo_camera.h"

namespace cubreach::dds_camera {

/// Options of the `dds` backend (`cameras: {backend: dds, options: {...}}`): the transport
/// keys are the daemon's `dds` section's (domain_id, interface, allow_multicast, peers), with
/// its loopback defaults.
struct DdsCameraOptions : dds::DdsTransport {
  /// ROS topics of the eyes' images (full names: a ROS namespace is part of them).
  std::string left_topic{"cubreach/left/image_raw"};
  std::string right_topic{"cubreach/right/image_raw"};
  /// A left and a right image are one pair when their stamps differ by at most this [s].
  double pair_tolerance_s{0.005};
  /// The images' size: any other is refused (the intrinsics are for this one).
  int width{320};
  int height{240};
  /// OpenCV calibration files of the eyes (may be one stereo file for both); empty: the
  /// iCub's nominal intrinsics scaled to width × height (cv_camera/calibration.h).
  std::filesystem::path left_calibration;
  std::filesystem::path right_calibration;
};

/// What the camera took and what it refused.
struct DdsCameraCounters {
  std::uint64_t received{0};      ///< images taken from DDS, good or not
  std::uint64_t pairs{0};         ///< pairs given by Grab
  std::uint64_t unpaired{0};      ///< good images dropped without a partner within the tolerance
  std::uint64_t bad_encoding{0};  ///< neither rgb8 nor bgr8
  std::uint64_t wrong_size{0};    ///< another width or height than the options'
  std::uint64_t malformed{0};     ///< step < 3·width, or data shorter than step·height
  std::uint64_t rejected() const { return bad_encoding + wrong_size + malformed; }
};

/// Not copyable. Grab from one thread at a time (the vision thread); intrinsics and counters
/// from any.
class DdsStereoCamera final : public hal::StereoCamera {
 public:
  /// Readers of both topics (best effort, a few deep: pairing needs the partner's image a
  /// moment later) on `participant`, or on a participant of its own in the options' domain
  /// when null. It does not wait for a publisher: until one comes, Grab times out. Throws
  /// dds::DdsError; std::runtime_error naming a calibration file that cannot be used;
  /// std::invalid_argument for bad options.
  explicit DdsStereoCamera(const DdsCameraOptions& options,
                           std::shared_ptr<dds::Participant> participant = nullptr);
  ~DdsStereoCamera() override;

  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override;

  /// Waits up to `timeout_ns` for a pair not given before: the newest left and right images
  /// whose stamps differ by at most pair_tolerance_s, newer than the last pair given. The
  /// images are converted to BGR into `frame`'s buffers; capture times are the stamps on
  /// this host's CLOCK_MONOTONIC (stamp − rt::RealtimeOffsetNanos()); `frame->sequence` is
  /// the count of pairs given. Images of another encoding or size, or truncated, are counted
  /// (counters()), logged once per kind and dropped: never a fault, since the next ones may
  /// be good. kTimeout when no pair came in time.
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override;

  DdsCameraCounters counters() const;
  /// The last image refused, and why (empty when none was).
  std::string last_rejection() const;
  /// Writers matched by each reader now.
  std::uint32_t matched(hal::Eye eye) const;
  const DdsCameraOptions& options() const { return options_; }

 private:
  struct Image {
    std::int64_t stamp_ns{0};  ///< wall clock, as sent
    cv::Mat bgr;
  };
  /// Takes what each reader holds into the eyes' queues.
  void Drain();
  void Accept(hal::Eye eye, const void* sample);
  void Reject(std::atomic<std::uint64_t>* counter, int kind, const std::string& why);
  /// The newest pair within the tolerance into `frame`; false when there is none.
  bool TryPair(hal::StereoFrame* frame);

  DdsCameraOptions options_;
  std::int64_t tolerance_ns_{0};
  hal::CameraIntrinsics intrinsics_[2];
  std::shared_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::Endpoint> readers_[2];
  dds_entity_t waitset_{0};
  std::deque<Image> queue_[2];
  std::int64_t last_left_ns_{0}, last_right_ns_{0};  ///< stamps of the last pair given
  std::uint64_t sequence_{0};
  std::atomic<std::uint64_t> received_{0}, pairs_{0}, unpaired_{0}, bad_encoding_{0},
      wrong_size_{0}, malformed_{0};
  std::atomic<bool> logged_[3]{};  // per kind of rejection: logged once
  mutable std::mutex rejection_mutex_;
  std::string last_rejection_;
};

/// Registers the backend "dds" with hal::Cameras().
void RegisterBackend();

}  // namespace cubreach::dds_camera

namespace cubreach::config {
template <>
struct Schema<dds_camera::DdsCameraOptions> {
  static void Describe(Fields<dds_camera::DdsCameraOptions>* f);
};
}  // namespace cubreach::config
