#pragma once

/// @file
/// The ROS 2 messages cubreach exchanges, as plain structs that mirror the ROS definitions
/// (common_interfaces, rcl_interfaces) field for field and in the same order: the order is the
/// CDR layout (ros2/cdr.h), and the names are those of the .msg files (ros2/message_types.h).
/// No ROS 2 or DDS header is needed to use them.

#include <cstdint>
#include <string>
#include <vector>

namespace cubreach::ros2 {

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch.
struct Time {
  std::int32_t sec{};
  std::uint32_t nanosec{};
  bool operator==(const Time&) const = default;
};

/// builtin_interfaces/msg/Duration: same fields as Time.
struct Duration {
  std::int32_t sec{};
  std::uint32_t nanosec{};
  bool operator==(const Duration&) const = default;
};

/// std_msgs/msg/Header.
struct Header {
  Time stamp;
  std::string frame_id;
  bool operator==(const Header&) const = default;
};

/// sensor_msgs/msg/JointState.
struct JointState {
  Header header;
  std::vector<std::string> name;
  std::vector<double> position;
  std::vector<double> velocity;
  std::vector<double> effort;
  bool operator==(const JointState&) const = default;
};

/// geometry_msgs/msg/Point.
struct Point {
  double x{};
  double y{};
  double z{};
  bool operator==(const Point&) const = default;
};

/// geometry_msgs/msg/PointStamped.
struct PointStamped {
  Header header;
  Point point;
  bool operator==(const PointStamped&) const = default;
};

/// sensor_msgs/msg/Image.
struct Image {
  Header header;
  std::uint32_t height{};
  std::uint32_t width{};
  std::string encoding;
  std::uint8_t is_bigendian{};
  std::uint32_t step{};
  std::vector<std::uint8_t> data;
  bool operator==(const Image&) const = default;
};

/// std_msgs/msg/String.
struct String {
  std::string data;
  bool operator==(const String&) const = default;
};

/// trajectory_msgs/msg/JointTrajectoryPoint.
struct JointTrajectoryPoint {
  std::vector<double> positions;
  std::vector<double> velocities;
  std::vector<double> accelerations;
  std::vector<double> effort;
  Duration time_from_start;
  bool operator==(const JointTrajectoryPoint&) const = default;
};

/// trajectory_msgs/msg/JointTrajectory.
struct JointTrajectory {
  Header header;
  std::vector<std::string> joint_names;
  std::vector<JointTrajectoryPoint> points;
  bool operator==(const JointTrajectory&) const = default;
};

/// std_msgs/msg/MultiArrayDimension.
struct MultiArrayDimension {
  std::string label;
  std::uint32_t size{};
  std::uint32_t stride{};
  bool operator==(const MultiArrayDimension&) const = default;
};

/// std_msgs/msg/MultiArrayLayout.
struct MultiArrayLayout {
  std::vector<MultiArrayDimension> dim;
  std::uint32_t data_offset{};
  bool operator==(const MultiArrayLayout&) const = default;
};

/// std_msgs/msg/Float64MultiArray.
struct Float64MultiArray {
  MultiArrayLayout layout;
  std::vector<double> data;
  bool operator==(const Float64MultiArray&) const = default;
};

/// The Time `ns` nanoseconds after the epoch (negative: before it), with nanosec in
/// [0, 1e9) as ROS normalises it (rclcpp::Time's conversion). Seconds outside int32 saturate.
Time TimeFromNanos(std::int64_t ns);

/// Nanoseconds since the epoch of `t`.
std::int64_t NanosOf(const Time& t);

}  // namespace cubreach::ros2
