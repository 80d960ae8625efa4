#include "dds/participant.h"

#include <map>
#include <mutex>

#include <fmt/format.h>

namespace cubreach::dds {
namespace {

// The domains this process created, with their participants' count: deleting a domain
// deletes every participant in it, so the last participant deletes it, not the first made.
struct Domains {
  std::mutex mutex;
  std::map<dds_domainid_t, std::pair<dds_entity_t, int>> created;  // id → (handle, users)
};
Domains& ProcessDomains() {
  static Domains* domains = new Domains;  // never destroyed: participants may outlive statics
  return *domains;
}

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
  Domains& domains = ProcessDomains();
  std::lock_guard lock(domains.mutex);
  if (auto it = domains.created.find(domain_id); it != domains.created.end()) {
    ++it->second.second;  // made by an earlier participant of this process: shared
    domain_ = it->second.first;
  } else {
    const dds_entity_t domain = dds_create_domain(domain_id, xml.c_str());
    if (domain >= 0) {
      domain_ = domain;
      domains.created[domain_id] = {domain, 1};
    } else if (domain != DDS_RETCODE_PRECONDITION_NOT_MET) {  // not "exists already"
      throw DdsError(
          fmt::format("creating domain {} on interface '{}'", config.domain_id, config.interface),
          domain);
    }
  }
  QosDeleter qos{dds_create_qos()};
  // rmw's participant USER_DATA: with an enclave, ROS 2's graph cache knows the participant.
  static constexpr char kUserData[] = "enclave=/;";
  dds_qset_userdata(qos.qos, kUserData, sizeof kUserData - 1);
  participant_ = dds_create_participant(domain_id, qos.qos, nullptr);
  if (participant_ < 0) {
    const dds_return_t code = participant_;
    ReleaseDomain();
    throw DdsError(fmt::format("creating a participant in domain {}", config.domain_id), code);
  }
}

// Called with the domains' mutex held.
void Participant::ReleaseDomain() {
  if (domain_ <= 0) return;
  auto& created = ProcessDomains().created;
  const auto id = static_cast<dds_domainid_t>(config_.domain_id);
  if (auto it = created.find(id); it != created.end() && --it->second.second == 0) {
    created.erase(it);
    dds_delete(domain_);
  }
  domain_ = 0;
}

Participant::~Participant() {
  std::lock_guard lock(ProcessDomains().mutex);
  dds_delete(participant_);
  ReleaseDomain();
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
  // The topic itself gets no QoS: every policy is the endpoint's, so that a reader and a
  // writer of one topic with different QoS (a best-effort image reader a few deep, a
  // keep-last-1 writer) can be made on one participant (Cyclone refuses a second topic
  // entity whose QoS differs from the first's: "Inconsistent Policy").
  topic_ = Check(
      dds_create_topic(participant.handle(), descriptor, topic_name_.c_str(), nullptr, nullptr),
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
