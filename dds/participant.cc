#include "dds/participant.h"

#include <fmt/format.h>

namespace cubreach::dds {
namespace {

// Deletes a qos object when it goes out of scope.
struct QosDeleter {
  dds_qos_t* qos;
  ~QosDeleter() { dds_delete_qos(qos); }
};

dds_entity_t Check(dds_entity_t entity, std::string_view what) {
  if (entity < 0) throw DdsError(what, entity);
  return entity;
}

}  // namespace

DdsError::DdsError(std::string_view what, dds_return_t code)
    : std::runtime_error(fmt::format("DDS: {}: {}", what, dds_strretcode(code))) {}

Participant::Participant(const DdsConfig& config) : config_(config) {
  const std::string xml = CycloneConfigXml(config);
  const auto domain_id = static_cast<dds_domainid_t>(config.domain_id);
  const dds_entity_t domain = dds_create_domain(domain_id, xml.c_str());
  if (domain >= 0) {
    domain_ = domain;
  } else if (domain != DDS_RETCODE_PRECONDITION_NOT_MET) {  // not "exists already"
    throw DdsError(
        fmt::format("creating domain {} on interface '{}'", config.domain_id, config.interface),
        domain);
  }
  QosDeleter qos{dds_create_qos()};
  // rmw's participant USER_DATA: with an enclave, ROS 2's graph cache knows the participant.
  static constexpr char kUserData[] = "enclave=/;";
  dds_qset_userdata(qos.qos, kUserData, sizeof kUserData - 1);
  participant_ = dds_create_participant(domain_id, qos.qos, nullptr);
  if (participant_ < 0) {
    const dds_return_t code = participant_;
    if (domain_ > 0) dds_delete(domain_);
    throw DdsError(fmt::format("creating a participant in domain {}", config.domain_id), code);
  }
}

Participant::~Participant() {
  dds_delete(participant_);
  if (domain_ > 0) dds_delete(domain_);
}

Endpoint::Endpoint(const Participant& participant, Kind kind, std::string_view ros_topic,
                   const dds_topic_descriptor_t* descriptor, std::string_view type_hash, RosQos qos)
    : kind_(kind), topic_name_(RosTopicName(participant.config().topic_prefix, ros_topic)) {
  QosDeleter q{dds_create_qos()};
  dds_qset_reliability(q.qos, qos.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_INFINITY);
  dds_qset_durability(q.qos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q.qos, DDS_HISTORY_KEEP_LAST, qos.depth);
  dds_qset_liveliness(q.qos, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
  dds_qset_writer_data_lifecycle(q.qos, false);
  const std::string user_data = fmt::format("typehash={};", type_hash);
  dds_qset_userdata(q.qos, user_data.data(), user_data.size());
  topic_ =
      Check(dds_create_topic(participant.handle(), descriptor, topic_name_.c_str(), q.qos, nullptr),
            fmt::format("creating topic {}", topic_name_));
  endpoint_ = kind == Kind::kWriter
                  ? dds_create_writer(participant.handle(), topic_, q.qos, nullptr)
                  : dds_create_reader(participant.handle(), topic_, q.qos, nullptr);
  if (endpoint_ < 0) {
    const dds_return_t code = endpoint_;
    dds_delete(topic_);
    throw DdsError(fmt::format("creating a {} of {}", kind == Kind::kWriter ? "writer" : "reader",
                               topic_name_),
                   code);
  }
}

Endpoint::~Endpoint() {
  dds_delete(endpoint_);
  dds_delete(topic_);
}

std::uint32_t Endpoint::matched() const {
  if (kind_ == Kind::kWriter) {
    dds_publication_matched_status_t status{};
    if (dds_get_publication_matched_status(endpoint_, &status) < 0) return 0;
    return status.current_count;
  }
  dds_subscription_matched_status_t status{};
  if (dds_get_subscription_matched_status(endpoint_, &status) < 0) return 0;
  return status.current_count;
}

}  // namespace cubreach::dds
