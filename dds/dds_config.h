#pragma once

/// @file
/// The daemon's `dds` section: whether it joins a DDS domain, on which interface, and which
/// ROS 2 topics it publishes (docs/dds.md). Off by default. The transport defaults keep
/// every packet on this host: the loopback interface, multicast off, and 127.0.0.1 as the only
/// unicast discovery peer. A robot PC that serves laptops names its network interface and
/// the peers (or turns multicast on) explicitly.

#include <string>
#include <vector>

#include "core/config_schema.h"

namespace cubreach::dds {

/// The topics cubreachd can publish, by their names in `dds.topics`.
inline constexpr std::string_view kJointStatesTopic = "joint_states";
inline constexpr std::string_view kStatusTopic = "status";
inline constexpr std::string_view kBallTopic = "ball";
/// `cubreach/markers/<name>`: each hand marker triangulated, named by its colour.
inline constexpr std::string_view kMarkersTopic = "markers";
/// cubreach/left/image_raw and cubreach/right/image_raw (sensor_msgs/Image, rgb8): the pairs
/// the vision thread grabs. Not in the default topics: images are heavy on a shared network.
inline constexpr std::string_view kImagesTopic = "images";

/// Where DDS traffic goes: the domain, the interface, multicast and the unicast peers. Its
/// own struct (and schema), so that every DDS user's config — the daemon's `dds` section,
/// the `dds` camera backend's options — spells and checks these keys alike.
struct DdsTransport {
  int domain_id{0};  ///< ROS_DOMAIN_ID of the graph to join
  /// The network interface DDS uses (name or address). Loopback by default: traffic leaves
  /// this host only when the config says so.
  std::string interface { "lo" };
  bool allow_multicast{false};
  /// Unicast discovery peers (needed when multicast is off).
  std::vector<std::string> peers{"127.0.0.1"};
};

struct DdsConfig : DdsTransport {
  bool enabled{false};
  /// ROS namespace of every topic, e.g. "icub": rt/icub/joint_states; empty = the root.
  std::string topic_prefix{};
  /// What is published: joint_states (sensor_msgs/JointState), status (std_msgs/String,
  /// the `status` JSON), ball and markers (geometry_msgs/PointStamped in the root frame).
  std::vector<std::string> topics{std::string(kJointStatesTopic), std::string(kStatusTopic),
                                  std::string(kBallTopic), std::string(kMarkersTopic)};
  /// Take commands from the graph: `cubreach/reach_goal` (geometry_msgs/PointStamped in the
  /// root frame: reach that point). Off by default: DDS without its security plugins lets any
  /// host that reaches the interface publish.
  bool accept_commands{false};
  double joint_states_rate_hz{100.0};
  double status_rate_hz{5.0};
  double ball_rate_hz{30.0};  ///< the ball's and the markers' messages, at most
  /// Image pairs per second at most (topic "images"): the vision thread offers every pair.
  double images_rate_hz{10.0};
};

/// Cyclone DDS's configuration (XML) for `config`: its interface, multicast and peers, and
/// the domain id. Passed to dds_create_domain, so that the daemon does not depend on
/// CYCLONEDDS_URI.
std::string CycloneConfigXml(const DdsConfig& config);

/// The DDS topic name of ROS topic `name` under namespace `prefix`, as rmw_cyclonedds makes
/// it: "rt/" + prefix + "/" + name, without doubled or trailing slashes. E.g. ("", "joint_states")
/// → "rt/joint_states", ("icub", "cubreach/ball") → "rt/icub/cubreach/ball".
std::string RosTopicName(std::string_view prefix, std::string_view name);

bool Publishes(const DdsConfig& config, std::string_view topic);

/// A ROS name: letters, digits, '_' and '/' (rcl's rules, simplified: no '~', no '{}').
bool RosNameSafe(std::string_view text);

}  // namespace cubreach::dds

namespace cubreach::config {
template <>
struct Schema<dds::DdsTransport> {
  static void Describe(Fields<dds::DdsTransport>* f);
};
template <>
struct Schema<dds::DdsConfig> {
  static void Describe(Fields<dds::DdsConfig>* f);
};
}  // namespace cubreach::config
