#pragma once

/// @file
/// DDS in the tests stays on this machine: the CYCLONEDDS_URI of a test's own DDS processes
/// (loopback, multicast off, 127.0.0.1 as the only peer; ../shared/reference/ros2-dds-mcap.md
/// §0), and the tests' independent ROS 2 peer (tests/dds/ros_listener).

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <stdexcept>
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

/// A DDS domain no other test process on this machine uses while this one runs: the first of
/// 1 … 230 whose lock file (/tmp/cubreach-dds-domain-N.lock) this process can lock. The lock is
/// held until the process ends, so concurrent tests (ctest -j) never share a domain and hear
/// each other. Each call takes another domain.
inline int LockDdsDomain() {
  for (int domain = 1; domain <= 230; ++domain) {
    const std::string path = "/tmp/cubreach-dds-domain-" + std::to_string(domain) + ".lock";
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return domain;  // fd kept open: the lock stays
    ::close(fd);
  }
  throw std::runtime_error("no free DDS domain for the test (230 in use)");
}

/// tests/dds/ros_listener, built beside every test executable (build/tests).
inline std::filesystem::path RosListenerExe() {
  return std::filesystem::read_symlink("/proc/self/exe").parent_path() / "ros_listener";
}

}  // namespace cubreach::test_support
