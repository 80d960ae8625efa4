#pragma once

/// @file
/// cubreachd's vision thread (`cubreachd-vis`): grabs stereo pairs, detects the ball and the
/// markers in one pass per eye, in search windows around the controller's hints, and
/// publishes the detections to the controller. A reload's settings arrive through
/// RetuneVision and are swapped in before the next frame.
///
/// Threads: the vision thread owns the pipeline and the settings in use; it reads the hints
/// and writes the detections only through their triple buffers. RetuneVision is for the
/// reloading thread, Stats and age_s for any thread (atomics, or a mutex the loop never
/// takes); Start and Stop for one thread at a time.

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>

#include "apps/common/daemon_config.h"
#include "control/controller.h"
#include "hal/stereo_camera.h"
#include "rt/event_log.h"
#include "rt/triple_buffer.h"
#include "vision/detection.h"

namespace cubreach::vision {
class Pipeline;
}

namespace cubreach::daemon {

/// The vision figures of `status` (`activity.vision`).
struct VisionStats {
  bool running{false};
  std::string colors;  ///< the colour database in use
  std::uint64_t reloads{0};
  std::uint64_t frames{0};
  std::uint64_t grab_timeouts{0};
  bool cameras_failed{false};
  std::string camera_error;  ///< the last failure's reason (kept after the cameras are back)
  double detect_ms_max{0.0};
};

/// Takes the pairs the vision thread grabs, on that thread (the daemon's image topics,
/// image_publisher.h): it must return at once, copying what it keeps.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void Offer(const hal::StereoFrame& frame) = 0;
};

/// The vision thread and what it owns. Not copyable.
class VisionWorker {
 public:
  /// The pipeline of `vision`: throws config::ConfigError naming the key (no file) for
  /// another number of objects than six or an unknown colour, and for a database that does
  /// not load.
  static std::unique_ptr<vision::Pipeline> MakePipeline(const app::VisionConfig& vision);

  /// `pipeline`: MakePipeline(vision), or null for no vision (Start then does nothing and
  /// RetuneVision refuses). `cameras` may be null (no vision either). `events` may be null.
  /// The exchanges (`detections` written, `hints` read) and `events` must outlive this.
  VisionWorker(const app::VisionConfig& vision, std::unique_ptr<vision::Pipeline> pipeline,
               hal::StereoCamera* cameras, rt::EventLog* events,
               rt::TripleBuffer<vision::StereoDetections>& detections,
               rt::TripleBuffer<control::VisionHints>& hints,
               const std::array<int, 5>& marker_objects);
  /// Stops the thread and waits for it.
  ~VisionWorker();
  VisionWorker(const VisionWorker&) = delete;
  VisionWorker& operator=(const VisionWorker&) = delete;

  /// Starts and stops the thread (idempotent).
  void Start();
  void Stop();

  /// A reload's vision settings (colour database, objects' thresholds, fit method, search
  /// windows): the new pipeline is built here (~0.1 s) and the thread takes it before its
  /// next frame. Throws config::ConfigError (its key set, no file) when they cannot be used;
  /// the running ones stay.
  void RetuneVision(const app::VisionConfig& vision);

  /// Capture time of the newest published detections on the robot's clock [ns];
  /// numeric_limits::min() before the first.
  std::int64_t last_capture_ns() const { return last_capture_ns_.load(std::memory_order_acquire); }
  /// Age of the newest detections at `now_ns` [s]; +∞ when there are none.
  double age_s(std::int64_t now_ns) const;

  VisionStats Stats() const;

  /// Every pair grabbed from now on is offered to `sink` after its detection (null: none).
  /// Any thread; the sink is kept alive while the vision thread offers it a pair.
  void SetFrameSink(std::shared_ptr<FrameSink> sink);

 private:
  void Loop(std::stop_token stop);

  const double grab_timeout_s_;
  const bool search_windows_at_start_;
  const double window_half_size_px_at_start_;
  const bool has_vision_;
  hal::StereoCamera* const cameras_;
  rt::EventLog* const events_;
  rt::TripleBuffer<vision::StereoDetections>& detections_;
  rt::TripleBuffer<control::VisionHints>& hints_;
  const std::array<int, 5> marker_objects_;
  std::unique_ptr<vision::Pipeline> pipeline_;  // the thread's once it runs

  std::jthread thread_;
  std::atomic<std::int64_t> last_capture_ns_{std::numeric_limits<std::int64_t>::min()};
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::uint64_t> grab_timeouts_{0};
  std::atomic<bool> camera_gone_{false};
  std::atomic<double> detect_ms_max_{0.0};

  mutable std::mutex info_mutex_;  // camera_error_, colors_ (never the loop)
  std::string camera_error_;
  std::string colors_;  // in use

  // A reload's settings: RetuneVision's thread → the vision thread.
  struct Settings {
    std::unique_ptr<vision::Pipeline> pipeline;
    bool search_windows{true};
    double window_half_size_px{40.0};
    std::string colors;  // the colour database file, for Stats
  };
  std::mutex next_mutex_;
  std::unique_ptr<Settings> next_;  // under next_mutex_
  std::atomic<bool> next_pending_{false};
  std::atomic<std::uint64_t> retunes_{0};  // taken by the vision thread

  mutable std::mutex sink_mutex_;  // held only to copy sink_ (never by the loop)
  std::shared_ptr<FrameSink> sink_;
};

}  // namespace cubreach::daemon
