#pragma once

/// @file
/// What names a ROS 2 message type outside its bytes: its ROS and DDS names, the ros2msg
/// schema text an MCAP file or rosbag2 stores with it, and its RIHS01 type hash (the
/// `typehash=` of a ROS endpoint's USER_DATA).

#include <span>
#include <string>
#include <string_view>

#include "ros2/messages.h"

namespace cubreach::ros2 {

/// One message type's names, schema and hash.
struct MessageType {
  /// "sensor_msgs/msg/JointState": the name in the ROS graph and an MCAP schema's name.
  std::string_view ros_name;
  /// "sensor_msgs::msg::dds_::JointState_": the DDS type name rmw_cyclonedds and rmw_fastrtps
  /// register (the DDS side must use exactly this to match a ROS endpoint).
  std::string_view dds_name;
  /// The ros2msg schema: the type's .msg text (comments removed), then for each type it
  /// depends on, directly or not, a line of 80 '=', "MSG: pkg/Type" and that type's text, as
  /// rosbag2 writes it and MCAP's ros2msg encoding expects.
  std::string_view definition;
  /// "RIHS01_" and 64 hex digits: the SHA-256 of the type's description (rosidl's
  /// calculate_type_hash); checked by tests/ros2/rihs01.py.
  std::string_view type_hash;
};

/// The type of a message of ros2/messages.h. Defined (explicitly specialised in the .cc) for
/// every struct there.
template <class T>
const MessageType& TypeOf();

template <>
const MessageType& TypeOf<Time>();
template <>
const MessageType& TypeOf<Duration>();
template <>
const MessageType& TypeOf<Header>();
template <>
const MessageType& TypeOf<String>();
template <>
const MessageType& TypeOf<MultiArrayDimension>();
template <>
const MessageType& TypeOf<MultiArrayLayout>();
template <>
const MessageType& TypeOf<Float64MultiArray>();
template <>
const MessageType& TypeOf<JointState>();
template <>
const MessageType& TypeOf<Image>();
template <>
const MessageType& TypeOf<Point>();
template <>
const MessageType& TypeOf<PointStamped>();
template <>
const MessageType& TypeOf<JointTrajectoryPoint>();
template <>
const MessageType& TypeOf<JointTrajectory>();

/// Every type above, in the order listed (for tables and tests).
std::span<const MessageType* const> AllMessageTypes();

/// "typehash=RIHS01_…;": the entry rmw adds to an endpoint's USER_DATA QoS (Iron and later),
/// which `ros2 topic info -v` shows.
std::string TypeHashUserData(const MessageType& type);

}  // namespace cubreach::ros2
