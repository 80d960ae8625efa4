#pragma once

/// @file
/// The files of a cubreachd recording folder and the MCAP file's topics, as the daemon writes
/// them (apps/cubreachd/recording.h, mcap_recording.h) and `cubreach report` reads them.

namespace cubreach::app {

inline constexpr char kRecordingMetaFile[] = "recording.json";
inline constexpr char kRecordingTable[] = "data/cycles.tsv";
inline constexpr char kRecordingMcap[] = "data/recording.mcap";
inline constexpr char kJointStatesRecordingTopic[] = "/joint_states";
/// std_msgs/Float64MultiArray: one recorded row; the channel's metadata "columns" and "units"
/// (tab-separated) name them.
inline constexpr char kTelemetryRecordingTopic[] = "/cubreach/telemetry";
/// geometry_msgs/PointStamped (frame "root"): the ball's estimate after each frame.
inline constexpr char kBallRecordingTopic[] = "/cubreach/ball";
/// geometry_msgs/PointStamped (frame "root"): `/cubreach/markers/<name>`, a hand marker
/// triangulated from a frame.
inline constexpr char kMarkersRecordingTopicPrefix[] = "/cubreach/markers/";
/// The frame of the ball's and the markers' positions, in recordings and on DDS: the iCub's
/// root frame (kinematics/).
inline constexpr char kPointsFrame[] = "root";

}  // namespace cubreach::app
