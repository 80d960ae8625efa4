#include "apps/cubreachd/mcap_recording.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "ros2/cdr.h"
#include "ros2/message_types.h"
#include "rt/clock.h"

namespace cubreach::daemon {

McapRecordingSink::McapRecordingSink(std::filesystem::path path, McapRecordingLayout layout,
                                     const std::atomic<std::int64_t>* t0_ns)
    : layout_(std::move(layout)), t0_ns_(t0_ns), writer_(std::move(path)) {
  const std::string reliable = ros2::OfferedQosYaml(true, 10);
  joints_channel_ = writer_.AddChannel(app::kJointStatesRecordingTopic,
                                       writer_.AddSchema(ros2::TypeOf<ros2::JointState>()),
                                       {{"offered_qos_profiles", reliable}});
  telemetry_channel_ = writer_.AddChannel(
      app::kTelemetryRecordingTopic, writer_.AddSchema(ros2::TypeOf<ros2::Float64MultiArray>()),
      {{"offered_qos_profiles", reliable},
       {"columns", fmt::format("{}", fmt::join(layout_.columns, "\t"))},
       {"units", fmt::format("{}", fmt::join(layout_.units, "\t"))}});
  const std::uint16_t point_schema = writer_.AddSchema(ros2::TypeOf<ros2::PointStamped>());
  ball_channel_ = writer_.AddChannel(app::kBallRecordingTopic, point_schema,
                                     {{"offered_qos_profiles", reliable}});
  for (std::size_t m = 0; m < layout_.marker_names.size(); ++m) {
    marker_channels_[m] =
        writer_.AddChannel(app::kMarkersRecordingTopicPrefix + layout_.marker_names[m],
                           point_schema, {{"offered_qos_profiles", reliable}});
  }
  point_.header.frame_id = app::kPointsFrame;
  joints_.name = layout_.joint_names;
  joints_.position.resize(layout_.joint_names.size());
  joints_.velocity.resize(layout_.joint_names.size());
  const auto n = static_cast<std::uint32_t>(layout_.columns.size());
  // The names are the channel's metadata, not in every message.
  telemetry_.layout.dim = {{"columns", n, n}};
  telemetry_.data.resize(layout_.columns.size());
}

void McapRecordingSink::Append(std::span<const double> row) {
  // t_s is (deadline − t0) · 1e-9 of an integer count of nanoseconds: rounding it back is
  // exact for recordings shorter than days.
  const std::int64_t since_t0_ns = std::llround(row[layout_.time_column] * 1e9);
  const std::int64_t stamp_ns =
      t0_ns_->load(std::memory_order_acquire) + since_t0_ns + rt::RealtimeOffsetNanos();
  joints_.header.stamp = ros2::TimeFromNanos(stamp_ns);
  for (std::size_t j = 0; j < joints_.name.size(); ++j) {
    joints_.position[j] = row[layout_.position_columns[j]];
    joints_.velocity[j] = row[layout_.velocity_columns[j]];
  }
  ros2::Encode(joints_, &bytes_);
  writer_.Write(joints_channel_, sequence_, stamp_ns, stamp_ns, bytes_);
  std::copy_n(row.begin(), telemetry_.data.size(), telemetry_.data.begin());
  ros2::Encode(telemetry_, &bytes_);
  writer_.Write(telemetry_channel_, sequence_, stamp_ns, stamp_ns, bytes_);
  if (row[layout_.new_frame_column] == 1.0) {
    point_.header.stamp = joints_.header.stamp;
    const auto write_point = [&](std::uint16_t channel, const std::array<std::size_t, 3>& at) {
      point_.point = {row[at[0]], row[at[1]], row[at[2]]};
      if (!std::isfinite(point_.point.x + point_.point.y + point_.point.z)) return;
      ros2::Encode(point_, &bytes_);
      writer_.Write(channel, sequence_, stamp_ns, stamp_ns, bytes_);
    };
    write_point(ball_channel_, layout_.ball_columns);
    for (std::size_t m = 0; m < layout_.marker_names.size(); ++m) {
      write_point(marker_channels_[m], layout_.marker_columns[m]);
    }
  }
  ++sequence_;
}

}  // namespace cubreach::daemon
