#pragma once

/// @file
/// The writer of a shared-memory stereo frame ring (frame_ring.h, docs/shm-camera.md): the
/// simulator publishes its rendered pairs with it, ShmStereoCamera reads them in other
/// processes.

#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "drivers/shm_camera/frame_ring.h"
#include "hal/stereo_camera.h"

namespace cubreach::shm_camera {

/// Creates `/NAME` and writes pairs into it. Not copyable. Publish from one thread at a time;
/// a heartbeat thread of its own tells readers the writer lives while no pair comes.
class ShmFramePublisher {
 public:
  /// Creates the object (mode 0660). A leftover one of a dead writer is replaced; one whose
  /// writer still runs is not (std::runtime_error naming its pid). std::invalid_argument for a
  /// bad name or geometry.
  ShmFramePublisher(const std::string& name, const RingGeometry& geometry,
                    std::int64_t heartbeat_period_ns = 100'000'000);
  /// Marks the ring closed and unlinks it (readers then fault).
  ~ShmFramePublisher();
  ShmFramePublisher(const ShmFramePublisher&) = delete;
  ShmFramePublisher& operator=(const ShmFramePublisher&) = delete;

  /// Copies `frame` (both images CV_8UC3 of the ring's size, else std::invalid_argument) into
  /// the next slot and makes it the newest pair. Its sequence in the ring is the count of
  /// pairs published (`frame.sequence` is not used); returns it.
  std::uint64_t Publish(const hal::StereoFrame& frame);

  const std::string& name() const { return name_; }
  const RingGeometry& geometry() const { return geometry_; }
  std::uint64_t published() const { return sequence_; }

 private:
  std::uint8_t* slot(std::uint64_t index) const;
  void Beat();

  std::string name_;
  RingGeometry geometry_;
  std::int64_t heartbeat_period_ns_;
  std::uint8_t* base_{nullptr};
  std::size_t bytes_{0};
  ino_t inode_{0};
  RingHeader* header_{nullptr};
  std::uint64_t sequence_{0};
  std::mutex mutex_;  // the heartbeat thread's wait, so that the destructor need not wait
  std::condition_variable wake_;
  bool stop_{false};
  std::thread heartbeat_;
};

}  // namespace cubreach::shm_camera
