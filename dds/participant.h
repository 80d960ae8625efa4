#pragma once

/// @file
/// A DDS domain participant and its ROS 2-shaped endpoints on Cyclone DDS's C API
/// (docs/dds.md). What makes a plain Cyclone endpoint one that ROS 2 tools see
/// (../shared/reference/ros2-dds-mcap.md §1): topic names "rt/…", type names
/// "<pkg>::msg::dds_::<T>_" (dds/ros_types.idl), final XCDR1 types without type information,
/// ROS 2's default QoS, `typehash=RIHS01_…;` in each endpoint's USER_DATA and `enclave=/;` in
/// the participant's.

#include <dds/dds.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "dds/dds_config.h"

namespace cubreach::dds {

/// A failed DDS call: what was being done and Cyclone's return code's text.
class DdsError : public std::runtime_error {
 public:
  DdsError(std::string_view what, dds_return_t code);
};

/// The ROS 2 QoS an endpoint offers or asks for: RELIABLE or BEST_EFFORT, VOLATILE,
/// KEEP_LAST `depth`, liveliness automatic, autodispose off (as rmw_cyclonedds sets it).
struct RosQos {
  bool reliable{true};
  int depth{10};
};
/// rmw_qos_profile_default: RELIABLE, KEEP_LAST 10.
inline constexpr RosQos kDefaultQos{true, 10};
/// For images: only the newest frame matters (BEST_EFFORT, KEEP_LAST 1).
inline constexpr RosQos kImageQos{false, 1};

/// One participant in the configured domain. The domain is created with the config's own
/// Cyclone configuration (CycloneConfigXml), so CYCLONEDDS_URI does not decide where the
/// daemon's traffic goes.
class Participant {
 public:
  /// Throws DdsError.
  explicit Participant(const DdsConfig& config);
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  ~Participant();

  dds_entity_t handle() const { return participant_; }
  const DdsConfig& config() const { return config_; }

 private:
  /// Drops this participant's use of the domain; the last user deletes it.
  void ReleaseDomain();

  DdsConfig config_;
  /// The domain this process made for the config (shared by every participant of this
  /// process in that domain, deleted by the last one); 0 when it was not made here.
  dds_entity_t domain_{0};
  dds_entity_t participant_{0};
};

/// A topic's writer or reader: the topic `RosTopicName(prefix, ros_topic)` of type
/// `descriptor`, with `type_hash` ("RIHS01_…") in its USER_DATA.
class Endpoint {
 public:
  enum class Kind { kWriter, kReader };
  /// Throws DdsError.
  Endpoint(const Participant& participant, Kind kind, std::string_view ros_topic,
           const dds_topic_descriptor_t* descriptor, std::string_view type_hash, RosQos qos);
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;
  ~Endpoint();

  dds_entity_t handle() const { return endpoint_; }
  /// The DDS topic name, e.g. "rt/joint_states".
  const std::string& topic_name() const { return topic_name_; }
  /// Writers: readers matched now; readers: writers matched now.
  std::uint32_t matched() const;

  /// Writers: publishes `sample` (a value of the descriptor's type). Returns Cyclone's code.
  dds_return_t Write(const void* sample) const { return dds_write(endpoint_, sample); }

 private:
  Kind kind_;
  std::string topic_name_;
  dds_entity_t topic_{0};
  dds_entity_t endpoint_{0};
};

}  // namespace cubreach::dds
