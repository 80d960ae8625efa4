#include "ros2/message_types.h"

#include <array>

namespace cubreach::ros2 {

namespace {

// The .msg texts (common_interfaces, rcl_interfaces; comments removed), field for field as
// ros2/messages.h mirrors them. Dependencies are named as the .msg files name them:
// "pkg/Type" across packages, "Type" within one.
#define CUBREACH_ROS2_TIME "int32 sec\nuint32 nanosec\n"
#define CUBREACH_ROS2_DURATION "int32 sec\nuint32 nanosec\n"
#define CUBREACH_ROS2_HEADER "builtin_interfaces/Time stamp\nstring frame_id\n"
#define CUBREACH_ROS2_STRING "string data\n"
#define CUBREACH_ROS2_DIMENSION "string label\nuint32 size\nuint32 stride\n"
#define CUBREACH_ROS2_LAYOUT "MultiArrayDimension[] dim\nuint32 data_offset\n"
#define CUBREACH_ROS2_FLOAT64_MULTI_ARRAY "MultiArrayLayout layout\nfloat64[] data\n"
#define CUBREACH_ROS2_JOINT_STATE                                                   \
  "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n" \
  "float64[] effort\n"
#define CUBREACH_ROS2_IMAGE                                                                    \
  "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n" \
  "uint32 step\nuint8[] data\n"
#define CUBREACH_ROS2_POINT "float64 x\nfloat64 y\nfloat64 z\n"
#define CUBREACH_ROS2_POINT_STAMPED "std_msgs/Header header\nPoint point\n"
#define CUBREACH_ROS2_TRAJECTORY_POINT                                                     \
  "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\n" \
  "builtin_interfaces/Duration time_from_start\n"
#define CUBREACH_ROS2_TRAJECTORY \
  "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points\n"

// What precedes each dependency's text: a line of 80 '=' and "MSG: pkg/Type".
#define CUBREACH_ROS2_MSG(name)                                                        \
  "================================================================================\n" \
  "MSG: " name "\n"

#define CUBREACH_ROS2_WITH_HEADER      \
  CUBREACH_ROS2_MSG("std_msgs/Header") \
  CUBREACH_ROS2_HEADER CUBREACH_ROS2_MSG("builtin_interfaces/Time") CUBREACH_ROS2_TIME

constexpr MessageType kTime{
    "builtin_interfaces/msg/Time", "builtin_interfaces::msg::dds_::Time_", CUBREACH_ROS2_TIME,
    "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"};
constexpr MessageType kDuration{
    "builtin_interfaces/msg/Duration", "builtin_interfaces::msg::dds_::Duration_",
    CUBREACH_ROS2_DURATION,
    "RIHS01_e8d009f659816f758b75334ee1a9ca5b5c0b859843261f14c7f937349599d93b"};
constexpr MessageType kHeader{
    "std_msgs/msg/Header", "std_msgs::msg::dds_::Header_",
    CUBREACH_ROS2_HEADER CUBREACH_ROS2_MSG("builtin_interfaces/Time") CUBREACH_ROS2_TIME,
    "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"};
constexpr MessageType kString{
    "std_msgs/msg/String", "std_msgs::msg::dds_::String_", CUBREACH_ROS2_STRING,
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"};
// MultiArrayDimension's and MultiArrayLayout's hashes are not in the reference's table of
// hashes seen on ROS systems: they are tests/ros2/rihs01.py's (which reproduces every one
// that is).
constexpr MessageType kMultiArrayDimension{
    "std_msgs/msg/MultiArrayDimension", "std_msgs::msg::dds_::MultiArrayDimension_",
    CUBREACH_ROS2_DIMENSION,
    "RIHS01_5e773a60a4c7fc8a54985f307c7837aa2994252a126c301957a24e31282c9cbe"};
constexpr MessageType kMultiArrayLayout{
    "std_msgs/msg/MultiArrayLayout", "std_msgs::msg::dds_::MultiArrayLayout_",
    CUBREACH_ROS2_LAYOUT CUBREACH_ROS2_MSG("std_msgs/MultiArrayDimension") CUBREACH_ROS2_DIMENSION,
    "RIHS01_4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6"};
constexpr MessageType kFloat64MultiArray{
    "std_msgs/msg/Float64MultiArray", "std_msgs::msg::dds_::Float64MultiArray_",
    CUBREACH_ROS2_FLOAT64_MULTI_ARRAY CUBREACH_ROS2_MSG("std_msgs/MultiArrayLayout")
        CUBREACH_ROS2_LAYOUT CUBREACH_ROS2_MSG("std_msgs/MultiArrayDimension")
            CUBREACH_ROS2_DIMENSION,
    "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"};
constexpr MessageType kJointState{
    "sensor_msgs/msg/JointState", "sensor_msgs::msg::dds_::JointState_",
    CUBREACH_ROS2_JOINT_STATE CUBREACH_ROS2_WITH_HEADER,
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"};
constexpr MessageType kImage{
    "sensor_msgs/msg/Image", "sensor_msgs::msg::dds_::Image_",
    CUBREACH_ROS2_IMAGE CUBREACH_ROS2_WITH_HEADER,
    "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"};
constexpr MessageType kPoint{
    "geometry_msgs/msg/Point", "geometry_msgs::msg::dds_::Point_", CUBREACH_ROS2_POINT,
    "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"};
constexpr MessageType kPointStamped{
    "geometry_msgs/msg/PointStamped", "geometry_msgs::msg::dds_::PointStamped_",
    CUBREACH_ROS2_POINT_STAMPED CUBREACH_ROS2_WITH_HEADER CUBREACH_ROS2_MSG("geometry_msgs/Point")
        CUBREACH_ROS2_POINT,
    "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897"};
constexpr MessageType kJointTrajectoryPoint{
    "trajectory_msgs/msg/JointTrajectoryPoint", "trajectory_msgs::msg::dds_::JointTrajectoryPoint_",
    CUBREACH_ROS2_TRAJECTORY_POINT CUBREACH_ROS2_MSG("builtin_interfaces/Duration")
        CUBREACH_ROS2_DURATION,
    "RIHS01_de8907036d8bd45aac6f30cc9044a3d4a329c42cbf719aff7d95a584cfa532d7"};
constexpr MessageType kJointTrajectory{
    "trajectory_msgs/msg/JointTrajectory", "trajectory_msgs::msg::dds_::JointTrajectory_",
    CUBREACH_ROS2_TRAJECTORY CUBREACH_ROS2_WITH_HEADER CUBREACH_ROS2_MSG(
        "trajectory_msgs/JointTrajectoryPoint")
        CUBREACH_ROS2_TRAJECTORY_POINT CUBREACH_ROS2_MSG("builtin_interfaces/Duration")
            CUBREACH_ROS2_DURATION,
    "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"};

constexpr std::array<const MessageType*, 13> kAll{&kTime,
                                                  &kDuration,
                                                  &kHeader,
                                                  &kString,
                                                  &kMultiArrayDimension,
                                                  &kMultiArrayLayout,
                                                  &kFloat64MultiArray,
                                                  &kJointState,
                                                  &kImage,
                                                  &kPoint,
                                                  &kPointStamped,
                                                  &kJointTrajectoryPoint,
                                                  &kJointTrajectory};

}  // namespace

template <>
const MessageType& TypeOf<Time>() {
  return kTime;
}
template <>
const MessageType& TypeOf<Duration>() {
  return kDuration;
}
template <>
const MessageType& TypeOf<Header>() {
  return kHeader;
}
template <>
const MessageType& TypeOf<String>() {
  return kString;
}
template <>
const MessageType& TypeOf<MultiArrayDimension>() {
  return kMultiArrayDimension;
}
template <>
const MessageType& TypeOf<MultiArrayLayout>() {
  return kMultiArrayLayout;
}
template <>
const MessageType& TypeOf<Float64MultiArray>() {
  return kFloat64MultiArray;
}
template <>
const MessageType& TypeOf<JointState>() {
  return kJointState;
}
template <>
const MessageType& TypeOf<Image>() {
  return kImage;
}
template <>
const MessageType& TypeOf<Point>() {
  return kPoint;
}
template <>
const MessageType& TypeOf<PointStamped>() {
  return kPointStamped;
}
template <>
const MessageType& TypeOf<JointTrajectoryPoint>() {
  return kJointTrajectoryPoint;
}
template <>
const MessageType& TypeOf<JointTrajectory>() {
  return kJointTrajectory;
}

std::span<const MessageType* const> AllMessageTypes() {
  return kAll;
}

std::string TypeHashUserData(const MessageType& type) {
  std::string out = "typehash=";
  out += type.type_hash;
  out += ';';
  return out;
}

}  // namespace cubreach::ros2
