#pragma once

/// @file
/// DDS in the tests stays on this machine: the CYCLONEDDS_URI of a test's own DDS processes
/// (loopback, multicast off, 127.0.0.1 as the only peer; ../shared/reference/ros2-dds-mcap.md
/// §0), and the tests' independent ROS 2 peer (tests/dds/ros_listener).

#include <filesystem>
#include <map>
#include <string>

namespace cubreach::test_support {

inline std::map<std::string, std::string> DdsLoopbackEnv() {
  return {{"CYCLONEDDS_URI",
           "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/>"
           "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><Peers>"
           "<Peer address=\"127.0.0.1\"/></Peers><ParticipantIndex>auto</ParticipantIndex>"
           "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex></Discovery></Domain>"
           "</CycloneDDS>"}};
}

/// tests/dds/ros_listener, built beside every test executable (build/tests).
inline std::filesystem::path RosListenerExe() {
  return std::filesystem::read_symlink("/proc/self/exe").parent_path() / "ros_listener";
}

}  // namespace cubreach::test_support
