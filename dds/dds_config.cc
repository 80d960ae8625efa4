#include "dds/dds_config.h"

#include <algorithm>
#include <array>
#include <optional>

#include <fmt/format.h>

namespace cubreach::dds {
namespace {

// Characters that would change the meaning of the XML the values are put into.
bool XmlSafe(std::string_view text) {
  return std::none_of(text.begin(), text.end(), [](char c) {
    return c == '<' || c == '>' || c == '&' || c == '"' || c == '\'';
  });
}

}  // namespace

bool RosNameSafe(std::string_view text) {
  return std::all_of(text.begin(), text.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '/';
  });
}

std::string CycloneConfigXml(const DdsConfig& config) {
  std::string peers;
  for (const std::string& peer : config.peers) {
    peers += fmt::format(R"(<Peer address="{}"/>)", peer);
  }
  // ParticipantIndex auto: several participants on one host find each other by unicast.
  return fmt::format(
      R"(<CycloneDDS><Domain id="{}"><General><Interfaces><NetworkInterface {}="{}"/>)"
      R"(</Interfaces><AllowMulticast>{}</AllowMulticast></General><Discovery>)"
      R"(<Peers>{}</Peers><ParticipantIndex>auto</ParticipantIndex>)"
      R"(<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>)",
      config.domain_id,
      std::any_of(config.interface.begin(), config.interface.end(),
                  [](char c) { return c == '.' || c == ':'; })
          ? "address"
          : "name",
      config.interface, config.allow_multicast ? "true" : "false", peers);
}

std::string RosTopicName(std::string_view prefix, std::string_view name) {
  std::string topic = "rt";
  for (std::string_view part : {prefix, name}) {
    std::size_t i = 0;
    while (i < part.size()) {
      const std::size_t slash = part.find('/', i);
      const std::size_t end = slash == std::string_view::npos ? part.size() : slash;
      if (end > i) {
        topic += '/';
        topic += part.substr(i, end - i);
      }
      i = end + 1;
    }
  }
  return topic;
}

bool Publishes(const DdsConfig& config, std::string_view topic) {
  return config.enabled &&
         std::find(config.topics.begin(), config.topics.end(), topic) != config.topics.end();
}

}  // namespace cubreach::dds

namespace cubreach::config {

void Schema<dds::DdsTransport>::Describe(Fields<dds::DdsTransport>* f) {
  using D = dds::DdsTransport;
  const auto xml_safe = [](const std::string& v) -> std::optional<std::string> {
    if (v.empty()) return "must not be empty";
    if (!dds::XmlSafe(v)) return "must not contain < > & \" or '";
    return std::nullopt;
  };
  f->Add("domain_id", &D::domain_id, "DDS domain (ROS_DOMAIN_ID)", Range{0, 232});
  f->Add("interface", &D::interface,
         "Network interface (name or address) DDS uses; lo keeps the traffic on this host",
         xml_safe);
  f->Add("allow_multicast", &D::allow_multicast,
         "Discover and send by multicast (off: only the unicast peers)");
  f->Add("peers", &D::peers, "Unicast discovery peers (addresses)",
         [xml_safe](const std::vector<std::string>& v) -> std::optional<std::string> {
           for (const std::string& peer : v) {
             if (auto problem = xml_safe(peer)) return fmt::format("'{}': {}", peer, *problem);
           }
           return std::nullopt;
         });
}

void Schema<dds::DdsConfig>::Describe(Fields<dds::DdsConfig>* f) {
  using D = dds::DdsConfig;
  f->Add("enabled", &D::enabled, "Join a DDS domain and publish the topics below");
  f->Include<dds::DdsTransport>();
  f->Add("topic_prefix", &D::topic_prefix,
         "ROS namespace of every topic (e.g. icub: rt/icub/joint_states); empty = the root",
         [](const std::string& v) -> std::optional<std::string> {
           if (!dds::RosNameSafe(v)) return "letters, digits, '_' and '/' only";
           return std::nullopt;
         });
  f->Add("topics", &D::topics, "Topics to publish: joint_states, status, ball, markers, images",
         [](const std::vector<std::string>& v) -> std::optional<std::string> {
           constexpr std::array known{dds::kJointStatesTopic, dds::kStatusTopic, dds::kBallTopic,
                                      dds::kMarkersTopic, dds::kImagesTopic};
           for (const std::string& topic : v) {
             if (std::find(known.begin(), known.end(), topic) == known.end()) {
               return fmt::format(
                   "unknown topic '{}' (joint_states, status, ball, markers, images)", topic);
             }
           }
           return std::nullopt;
         });
  f->Add("accept_commands", &D::accept_commands,
         "Take reach goals from cubreach/reach_goal (any host on the interface can publish: "
         "DDS has no security here)");
  f->Add("joint_states_rate_hz", &D::joint_states_rate_hz,
         "joint_states messages per second (at most the loop's rate)", Range{0.1, 10000.0});
  f->Add("status_rate_hz", &D::status_rate_hz, "status messages per second", Range{0.01, 100.0});
  f->Add("ball_rate_hz", &D::ball_rate_hz,
         "ball and marker messages per second at most (one per frame: the vision's rate)",
         Range{0.1, 1000.0});
  f->Add("images_rate_hz", &D::images_rate_hz,
         "Image pairs per second at most (topic images: the vision thread's pairs)",
         Range{0.1, 100.0});
}

}  // namespace cubreach::config
