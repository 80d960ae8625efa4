#pragma once

/// @file
/// cubreachd on the ROS 2 graph (the config's `dds` section, docs/dds.md): a participant in
/// the configured domain publishes
///   - `joint_states` (sensor_msgs/JointState): every joint group's positions and velocities,
///     the config's joint names, at `joint_states_rate_hz`;
///   - `cubreach/status` (std_msgs/String): the `status` reply's JSON, at `status_rate_hz`;
///   - `cubreach/ball` (geometry_msgs/PointStamped, frame "root"): the ball's estimate after
///     a frame, while the controller knows it;
///   - `cubreach/markers/<name>` (the same): each hand marker the frame triangulated (seen in
///     both eyes), named by its colour (app::MarkerNames);
///   the ball and the markers at most `ball_rate_hz` (a frame's, stamped with the cycle that
///   took it: the recording's MCAP file has the same messages).
/// Nothing in the real-time cycle waits on DDS: the cycle's telemetry phase (Observe) copies
/// one fixed-size joint sample into a lock-free ring every n-th cycle, and each frame's ball
/// and markers into another; a thread of its own drains the rings and writes the samples.
/// The status is read by that thread as the control socket reads it.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/daemon_cycle.h"
#include "control/feature_model.h"
#include "dds/dds_config.h"
#include "dds/participant.h"
#include "hal/joint_group.h"
#include "rt/spsc_ring.h"

namespace cubreach::daemon {

/// Joints published, over all groups; further joints are left out (the iCub has 53).
inline constexpr std::size_t kMaxPublishedJoints = 64;


/// One cycle's joints as the ring carries them. Plain.
struct JointSample {
  /// The cycle's deadline on the wall clock (rt::RealtimeOffsetNanos), as a recording stamps it
  std::int64_t stamp_ns{0};
  std::uint64_t cycle{0};
  std::array<double, kMaxPublishedJoints> position{};
  std::array<double, kMaxPublishedJoints> velocity{};
};

/// One frame's ball and markers as their ring carries them (control::TelemetryRecord's).
struct FrameSample {
  std::int64_t stamp_ns{0};                                           ///< as JointSample's
  std::array<double, 3> ball{};                                       ///< NaN while unknown
  std::array<std::array<double, 3>, control::kNumMarkers> markers{};  ///< NaN: unseen
};

class DdsPublisher final : public CycleObserver {
 public:
  /// `participant` and `groups` must outlive this object; `status` returns the
  /// `status` reply's result and may be called from the publishing thread. `marker_names`
  /// (app::MarkerNames; empty: no marker topics) name the markers' topics. Creates the
  /// writers of the topics its config publishes; throws dds::DdsError.
  DdsPublisher(const dds::Participant& participant, const std::vector<hal::JointGroup*>& groups,
               double loop_period_s, std::function<nlohmann::json()> status,
               const std::vector<std::string>& marker_names = {});
  DdsPublisher(const DdsPublisher&) = delete;
  DdsPublisher& operator=(const DdsPublisher&) = delete;
  ~DdsPublisher() override;

  /// Starts the publishing thread.
  void Start();
  /// Stops it (also at destruction).
  void Stop();

  /// Real-time side: every n-th cycle, the joints into their ring, and a new frame's ball and
  /// markers into theirs (dropped and counted when full). No allocation, lock or system call.
  void Observe(const rt::CycleInfo& info, const DaemonCycle& cycle, std::int64_t work_end_ns,
               const control::TelemetryRecord* record) override;

  /// {"domain_id", "interface", "topics": {topic: {"published", "matched"}}, "dropped"}
  nlohmann::json Status() const;

 private:
  struct Writer;
  void Run();
  void PublishJoints(JointSample& sample);
  void PublishStatus();
  void PublishFrame(const FrameSample& sample);

  dds::DdsConfig config_;
  std::vector<hal::JointGroup*> groups_;
  std::function<nlohmann::json()> status_;
  std::size_t num_joints_{0};
  std::vector<std::string> joint_names_;
  std::vector<char*> name_pointers_;  // into joint_names_, for the generated type
  std::uint64_t every_n_cycles_{1};

  std::unique_ptr<Writer> joints_, status_writer_, ball_;
  std::vector<std::unique_ptr<Writer>> markers_;  // none, or one per marker

  std::unique_ptr<rt::SpscRing<JointSample, 256>> ring_;
  std::unique_ptr<rt::SpscRing<FrameSample, 64>> frames_;
  std::uint64_t last_frame_record_{0};  // the loop's: the controller cycle of the last frame
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace cubreach::daemon
