#pragma once

/// @file
/// The daemon's recordings (`cubreach ctl record start|stop`): one row per control cycle
/// (or every n-th) with the cycle, its time, the supervisor state and fault, every joint's
/// position, velocity and set-point, the features, their targets and errors (NaN until the
/// daemon has vision and a model), each phase's time and the loop's timing. Layout of a recording
/// folder:
/// @code
///   recording.json    what, when, from which config; the columns and their units; at stop:
///                     rows written and dropped, "complete": true
///   data/cycles.tsv   the rows ("# " header of column names; data/cycles.tsv.partial while
///                     recording or after a crash)
///   data/recording.mcap  the same rows as MCAP (ROS 2 profile: /joint_states,
///                     /cubreach/telemetry, and per frame /cubreach/ball and
///                     /cubreach/markers/<name>: apps/cubreachd/mcap_recording.h)
/// @endcode
/// `cubreach report DIR` makes the plots (docs/daemon.md, "Recording").

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/daemon_cycle.h"
#include "apps/cubreachd/mcap_recording.h"
#include "apps/cubreachd/protocol.h"
#include "control/controller.h"
#include "control/feature_model.h"
#include "hal/joint_group.h"
#include "rt/loop.h"
#include "rt/recorder.h"

namespace cubreach::daemon {

/// Joints recorded, over all groups (the iCub has 53); further joints are left out.
inline constexpr std::size_t kMaxRecordedJoints = 64;
inline constexpr std::size_t kNumRecordedFeatures = control::kNumFeatures;
inline constexpr std::size_t kNumRecordedMarkers = control::kNumMarkers;
/// cycle, t_s, state, fault; q, qd, qref per joint; feature, target, error per feature;
/// new_frame, the ball (x, y, z), each marker (x, y, z); the time of each phase of the cycle
/// (CyclePhase); wake latency, compute time, overrun, missed periods.
inline constexpr std::size_t kRecordColumns = 4 + 3 * kMaxRecordedJoints +
                                              3 * kNumRecordedFeatures + 1 + 3 +
                                              3 * kNumRecordedMarkers + kNumCyclePhases + 4;
/// Rows queued between the loop and the writer (about 4 s at 1 kHz).
inline constexpr std::size_t kRecordRingCapacity = 4096;
using CycleRecorder = rt::Recorder<kRecordColumns, kRecordRingCapacity>;

/// What the activities' controller did in one cycle: the image features [px], in
/// control::FeatureIndex order (NaN: none), and the position set-points it wrote to the arm
/// and the head [rad] (control::TelemetryRecord's commands) when `commanding`.
struct ActivitySample {
  std::array<double, kNumRecordedFeatures> features{};
  std::array<double, kNumRecordedFeatures> targets{};
  std::array<double, kNumRecordedFeatures> errors{};
  bool commanding{false};
  std::array<double, 7> arm_command{};   ///< hal::kRightArm's joints in order
  std::array<double, 6> head_command{};  ///< hal::kHead's
  /// The record's frame: whether detections arrived in the controller's cycle `record_cycle`
  /// (a record stays the latest for several of the daemon's cycles).
  bool new_frame{false};
  std::uint64_t record_cycle{0};
  std::array<double, 3> ball{};  ///< root frame [m]; NaN while unknown
  /// The frame's markers, root frame [m]; NaN when unseen.
  std::array<std::array<double, 3>, kNumRecordedMarkers> markers{};
};

/// Fills `sample` from the controller's telemetry `record`: the estimated features, their
/// targets and errors (target − estimate), the commands. A feature the task does not control
/// (weight 0: a marker the reach does not use, or no target yet) has NaN as its target and
/// error: its target's 0.0 is no point (it drew crosses at (0, 0) and put the estimate itself
/// into the errors' RMS). Real-time safe.
void SampleTelemetry(const control::TelemetryRecord& record, ActivitySample* sample);

struct RecordingSetup {
  std::filesystem::path dir;  ///< where `record start` without a folder makes one (by time)
  int every_n_cycles{1};      ///< one row per this many cycles
  std::string backend;
  std::filesystem::path config_file;
  double period_s{0.001};
  rt::RecorderOptions writer{};
  /// The hand markers' names (MarkerNames), for their MCAP topics; empty: none recorded there.
  std::vector<std::string> marker_names;
};

/// The daemon cycle's telemetry phase calls Observe (DaemonCycle::AttachObserver).
class DaemonRecorder final : public CycleObserver {
 public:
  /// `groups` must outlive this object. Allocates the ring (a few MB) here.
  DaemonRecorder(const std::vector<hal::JointGroup*>& groups, RecordingSetup setup);
  DaemonRecorder(const DaemonRecorder&) = delete;
  DaemonRecorder& operator=(const DaemonRecorder&) = delete;
  ~DaemonRecorder() override;

  /// The column names and units, in order.
  const std::vector<std::string>& columns() const { return columns_; }
  const std::vector<std::string>& units() const { return units_; }

  // --- real-time side (the loop's thread, after the cycle) ---

  /// Records cycle `info` as `cycle` left it, `now_ns` being the time the cycle's work ended
  /// (CLOCK_MONOTONIC). `activity` may be null (no features: NaN). The set-points are the
  /// daemon's posture's, else the activity's controller's, else NaN. Real-time safe; does
  /// nothing when not recording.
  void Record(const rt::CycleInfo& info, const DaemonCycle& cycle, std::int64_t now_ns,
              const ActivitySample* activity = nullptr);
  /// Record, with the features and commands of the controller's telemetry `record` (may be
  /// null). Real-time safe.
  void Observe(const rt::CycleInfo& info, const DaemonCycle& cycle, std::int64_t work_end_ns,
               const control::TelemetryRecord* record) override;

  // --- control side ---

  /// Starts recording into `dir` (created; must be empty or absent) or, when empty, into a
  /// new folder under the configured one named by the UTC time. Returns the status. Throws
  /// std::runtime_error saying why it cannot.
  nlohmann::json Start(const std::filesystem::path& dir = {});
  /// Stops, finishes the table and recording.json; returns the summary (an error when not
  /// recording). `loop_running`: wait for the loop to acknowledge (false once it has ended).
  nlohmann::json Stop(bool loop_running = true);
  /// {"active", "dir", "records_written", "records_dropped", ...}
  nlohmann::json Status() const;
  bool recording() const { return recorder_->recording(); }
  /// `record start|stop` as a control-socket reply.
  nlohmann::json Handle(const Request& request);

 private:
  struct Channel {
    std::size_t group;
    std::size_t joint;
  };
  nlohmann::json Meta(bool complete, const rt::RecorderSummary* summary) const;
  McapRecordingLayout McapLayout() const;
  void WriteMeta(bool complete, const rt::RecorderSummary* summary) const;

  std::vector<hal::JointGroup*> groups_;
  RecordingSetup setup_;
  std::vector<Channel> channels_;  // recorded joints, in column order
  // The groups the activities' controller commands (groups_.size(): none such).
  std::size_t arm_group_{0}, head_group_{0};
  std::vector<std::string> columns_, units_;
  std::unique_ptr<CycleRecorder> recorder_;
  CycleRecorder::Row row_{};            // the loop's scratch row
  ActivitySample activity_{};           // the loop's scratch sample (Observe)
  std::uint64_t last_frame_record_{0};  // the controller cycle of the last frame recorded

  std::uint64_t every_{1};
  // Start counts the recordings; the loop takes the first cycle it records of a new one as
  // its time origin.
  std::atomic<std::uint64_t> session_{0};
  std::uint64_t seen_session_{0};  // loop side
  // Loop side: the first recorded cycle's deadline; the MCAP sink reads it after that
  // cycle's row (the ring orders the two).
  std::atomic<std::int64_t> t0_ns_{0};
  std::uint64_t first_cycle_{0};  // loop side

  std::filesystem::path dir_;  // control side
  std::string start_utc_;
  std::int64_t start_monotonic_ns_{0};
};

}  // namespace cubreach::daemon
