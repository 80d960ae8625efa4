#pragma once

/// @file
/// Two network namespaces joined by a veth pair (10.78.0.1/24 in `a`, 10.78.0.2/24 in `b`),
/// made by the test itself and deleted when it is done, so that DDS traffic between two
/// processes crosses a network interface without leaving this machine. Needs `ip netns` (root);
/// `ok()` is false, and `why()` says why, where it cannot be made.

#include <unistd.h>

#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "tests/support/process.h"

namespace cubreach::test_support {

class NetnsPair {
 public:
  NetnsPair() {
    static int made = 0;
    const std::string id = std::to_string(::getpid()) + "-" + std::to_string(made++);
    a_ = "cbt-a-" + id;
    b_ = "cbt-b-" + id;
    // Interface names: at most 15 characters.
    veth_a_ = ("cbta" + id).substr(0, 15);
    veth_b_ = ("cbtb" + id).substr(0, 15);
    const std::vector<std::vector<std::string>> steps = {
        {"netns", "add", a_},
        {"netns", "add", b_},
        {"link", "add", veth_a_, "type", "veth", "peer", "name", veth_b_},
        {"link", "set", veth_a_, "netns", a_},
        {"link", "set", veth_b_, "netns", b_},
        {"-n", a_, "addr", "add", std::string(kAddressA) + "/24", "dev", veth_a_},
        {"-n", b_, "addr", "add", std::string(kAddressB) + "/24", "dev", veth_b_},
        {"-n", a_, "link", "set", "lo", "up"},
        {"-n", b_, "link", "set", "lo", "up"},
        {"-n", a_, "link", "set", veth_a_, "up"},
        {"-n", b_, "link", "set", veth_b_, "up"},
    };
    for (const std::vector<std::string>& step : steps) {
      std::vector<std::string> argv{Ip()};
      argv.insert(argv.end(), step.begin(), step.end());
      std::string out, err;
      if (Run(argv, "/tmp/cubreach-netns-" + id, &out, &err) != 0) {
        why_ = "ip " + step[0] + " " + step[1] + ": " + (err.empty() ? "failed" : err);
        return;
      }
    }
    ok_ = true;
  }
  NetnsPair(const NetnsPair&) = delete;
  NetnsPair& operator=(const NetnsPair&) = delete;
  ~NetnsPair() {
    std::string out, err;
    // Deleting a namespace deletes its end of the veth pair, and with it the other end.
    for (const std::string& ns : {a_, b_}) {
      (void)Run({Ip(), "netns", "del", ns}, "/tmp/cubreach-netns-del", &out, &err);
    }
    // A pair not yet moved into a namespace (a set-up that failed half way).
    (void)Run({Ip(), "link", "del", veth_a_}, "/tmp/cubreach-netns-del", &out, &err);
  }

  static constexpr const char* kAddressA = "10.78.0.1";
  static constexpr const char* kAddressB = "10.78.0.2";

  bool ok() const { return ok_; }
  const std::string& why() const { return why_; }
  const std::string& veth_a() const { return veth_a_; }
  const std::string& veth_b() const { return veth_b_; }
  /// `argv` run inside namespace a (or b): `ip netns exec NS argv…`.
  std::vector<std::string> InA(const std::vector<std::string>& argv) const { return In(a_, argv); }
  std::vector<std::string> InB(const std::vector<std::string>& argv) const { return In(b_, argv); }

  /// CYCLONEDDS_URI for a process in namespace b talking to a: the veth, no multicast, a's
  /// address as the only peer.
  std::map<std::string, std::string> CycloneEnvInB() const {
    return {{"CYCLONEDDS_URI",
             "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"" + veth_b_ +
                 "\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
                 "<Peers><Peer address=\"" +
                 std::string(kAddressA) +
                 "\"/></Peers><ParticipantIndex>auto</ParticipantIndex>"
                 "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex></Discovery></Domain>"
                 "</CycloneDDS>"}};
  }

 private:
  static std::string Ip() {
    for (const char* path : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"}) {
      if (::access(path, X_OK) == 0) return path;
    }
    return "ip";
  }
  static std::vector<std::string> In(const std::string& ns, const std::vector<std::string>& argv) {
    std::vector<std::string> full{Ip(), "netns", "exec", ns};
    full.insert(full.end(), argv.begin(), argv.end());
    return full;
  }

  std::string a_, b_, veth_a_, veth_b_;
  bool ok_{false};
  std::string why_;
};

}  // namespace cubreach::test_support
