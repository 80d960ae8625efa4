#pragma once

/// @file
/// A recording's MCAP file (data/recording.mcap, docs/daemon.md "Recording"): the same cycles
/// as data/cycles.tsv, for the tools of the ROS 2 world (Foxglove, the mcap readers). Profile
/// ros2; per recorded cycle
///   - `/joint_states` (sensor_msgs/JointState): every recorded joint's position and velocity,
///     named as the config names them, stamped with the cycle's deadline on the wall clock
///     (rt::RealtimeOffsetNanos): the DDS publisher stamps a cycle alike, so a cycle that both
///     carry is the same bytes in the file as on the wire;
///   - `/cubreach/telemetry` (std_msgs/Float64MultiArray): the whole row of cycles.tsv (one
///     dimension, "columns"); the column names and units are the channel's metadata
///     ("columns" and "units", tab-separated);
/// and per row with a frame (column new_frame)
///   - `/cubreach/ball` (geometry_msgs/PointStamped, frame "root") while the ball is known;
///   - `/cubreach/markers/<name>` (the same) for each marker the frame triangulated.
/// The DDS publisher writes the ball and the markers of the same cycles (at most its rate):
/// those messages too are the same bytes.
/// Not recorded: the images (7 MB/s at 30 Hz) and the status (the rows hold its figures).
/// The file is written by the recorder's writer thread (rt::RowSink) and appears under its
/// name when the recording stops (until then: recording.mcap.partial).

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "apps/common/recording_files.h"
#include "control/feature_model.h"
#include "ros2/mcap_writer.h"
#include "ros2/messages.h"
#include "rt/recorder.h"

namespace cubreach::daemon {

/// Where the rows' values are.
struct McapRecordingLayout {
  std::vector<std::string> columns;
  std::vector<std::string> units;
  std::size_t time_column{1};            ///< t_s: seconds since the recording's first cycle
  std::vector<std::string> joint_names;  ///< the recorded joints, in column order
  std::vector<std::size_t> position_columns, velocity_columns;  ///< per joint
  std::size_t new_frame_column{0};
  std::array<std::size_t, 3> ball_columns{};
  /// The markers' names (their topics) and columns; no names: no marker topics.
  std::vector<std::string> marker_names;
  std::array<std::array<std::size_t, 3>, control::kNumMarkers> marker_columns{};
};

class McapRecordingSink final : public rt::RowSink {
 public:
  /// Creates `path`.partial. `t0_ns` is the CLOCK_MONOTONIC deadline of the recording's first
  /// cycle, set by the loop before it pushes that cycle's row (the ring orders the two); it
  /// must outlive this object. Throws std::system_error naming the file.
  McapRecordingSink(std::filesystem::path path, McapRecordingLayout layout,
                    const std::atomic<std::int64_t>* t0_ns);

  void Append(std::span<const double> row) override;
  /// The writer keeps the open chunk until it is full: rows since are in cycles.tsv.
  void Flush(bool /*sync*/) override {}
  void Finish() override { writer_.Finish(); }

 private:
  McapRecordingLayout layout_;
  const std::atomic<std::int64_t>* t0_ns_;
  ros2::McapWriter writer_;
  std::uint16_t joints_channel_{0}, telemetry_channel_{0}, ball_channel_{0};
  std::array<std::uint16_t, control::kNumMarkers> marker_channels_{};
  std::uint32_t sequence_{0};
  // Reused per row: nothing is allocated once the first row sized them.
  ros2::JointState joints_;
  ros2::Float64MultiArray telemetry_;
  ros2::PointStamped point_;
  std::vector<std::uint8_t> bytes_;
};

}  // namespace cubreach::daemon
