// A ROS 2-style subscriber for the tests, independent of the daemon's code: its own IDL
// (listener_types.idl), Cyclone's C API only, the transport from CYCLONEDDS_URI (the tests
// set loopback, no multicast). Prints one JSON line per sample received and exits after
// --count samples or --timeout-s seconds (exit 0 either way; the test counts the lines).
//
//   ros_listener --domain D --topic rt/joint_states --type joint_states [--count N]
//                [--timeout-s S] [--best-effort]
//
// Or it publishes one geometry_msgs/PointStamped, once a subscriber has matched, and exits 0
// once that subscriber has acknowledged it (3: no subscriber matched within the timeout):
//
//   ros_listener --domain D --topic rt/cubreach/reach_goal --publish-point X,Y,Z [--frame F]
//
// or one trajectory_msgs/JointTrajectory (stamp 0: now), joints and then each point as
// TIME:POSITION,POSITION…:
//
//   ros_listener --domain D --topic rt/cubreach/joint_trajectory
//                --publish-trajectory 'j0,j1@0.5:0.1,0.2@1.0:0.3,0.4'

#include <dds/dds.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "listener_types.h"

namespace {

nlohmann::json StampJson(const builtin_interfaces_msg_dds__Time_& t) {
  return {{"sec", t.sec_}, {"nanosec", t.nanosec_}};
}

template <typename Sequence>
nlohmann::json Numbers(const Sequence& s) {
  nlohmann::json out = nlohmann::json::array();
  for (std::uint32_t i = 0; i < s._length; ++i) out.push_back(s._buffer[i]);
  return out;
}

nlohmann::json ToJson(const sensor_msgs_msg_dds__JointState_& m) {
  nlohmann::json names = nlohmann::json::array();
  for (std::uint32_t i = 0; i < m.name_._length; ++i) names.push_back(m.name_._buffer[i]);
  return {{"stamp", StampJson(m.header_.stamp_)},
          {"frame_id", m.header_.frame_id_},
          {"name", names},
          {"position", Numbers(m.position_)},
          {"velocity", Numbers(m.velocity_)},
          {"effort", Numbers(m.effort_)}};
}
nlohmann::json ToJson(const std_msgs_msg_dds__String_& m) {
  return {{"data", m.data_}};
}
nlohmann::json ToJson(const geometry_msgs_msg_dds__PointStamped_& m) {
  return {{"stamp", StampJson(m.header_.stamp_)},
          {"frame_id", m.header_.frame_id_},
          {"point", {m.point_.x_, m.point_.y_, m.point_.z_}}};
}

template <typename T>
int Listen(dds_entity_t participant, const dds_topic_descriptor_t* descriptor,
           const std::string& topic_name, bool reliable, int count, double timeout_s) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_INFINITY);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 100);
  const dds_entity_t topic =
      dds_create_topic(participant, descriptor, topic_name.c_str(), nullptr, nullptr);
  if (topic < 0) {
    std::fprintf(stderr, "ros_listener: topic: %s\n", dds_strretcode(topic));
    return 1;
  }
  const dds_entity_t reader = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (reader < 0) {
    std::fprintf(stderr, "ros_listener: reader: %s\n", dds_strretcode(reader));
    return 1;
  }
  std::fprintf(stderr, "ros_listener: listening on %s\n", topic_name.c_str());
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  int received = 0;
  void* samples[1] = {nullptr};
  dds_sample_info_t info[1];
  while (received < count && std::chrono::steady_clock::now() < deadline) {
    const dds_return_t n = dds_take(reader, samples, info, 1, 1);
    if (n > 0 && info[0].valid_data) {
      std::printf("%s\n", ToJson(*static_cast<const T*>(samples[0])).dump().c_str());
      std::fflush(stdout);
      ++received;
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    if (n <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return 0;
}

// Waits for a subscriber of `writer`, writes `sample`, waits for the acknowledgement: 0, or
// 3 when no subscriber matched within the timeout.
int WriteOnceMatched(dds_entity_t writer, const std::string& topic_name, const void* sample,
                     double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  dds_publication_matched_status_t matched{};
  while (std::chrono::steady_clock::now() < deadline) {
    dds_get_publication_matched_status(writer, &matched);
    if (matched.current_count > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (matched.current_count == 0) {
    std::fprintf(stderr, "ros_listener: no subscriber matched %s\n", topic_name.c_str());
    return 3;
  }
  if (const dds_return_t rc = dds_write(writer, sample); rc != DDS_RETCODE_OK) {
    std::fprintf(stderr, "ros_listener: write: %s\n", dds_strretcode(rc));
    return 1;
  }
  return dds_wait_for_acks(writer, DDS_SECS(10)) == DDS_RETCODE_OK ? 0 : 4;
}

dds_entity_t ReliableWriter(dds_entity_t participant, const dds_topic_descriptor_t* descriptor,
                            const std::string& topic_name) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_INFINITY);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 10);
  const dds_entity_t topic =
      dds_create_topic(participant, descriptor, topic_name.c_str(), nullptr, nullptr);
  const dds_entity_t writer =
      topic < 0 ? topic : dds_create_writer(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer < 0) std::fprintf(stderr, "ros_listener: writer: %s\n", dds_strretcode(writer));
  return writer;
}

// 'j0,j1@0.5:0.1,0.2@1.0:0.3,0.4' into a JointTrajectory_ whose buffers are `names`, `values`.
int PublishTrajectory(dds_entity_t participant, const std::string& topic_name,
                      const std::string& spec, double timeout_s) {
  std::vector<std::string> parts;
  for (std::size_t begin = 0; begin <= spec.size();) {
    const std::size_t end = std::min(spec.find('@', begin), spec.size());
    parts.push_back(spec.substr(begin, end - begin));
    begin = end + 1;
  }
  const auto split = [](const std::string& text, char by) {
    std::vector<std::string> out;
    for (std::size_t begin = 0; begin <= text.size();) {
      const std::size_t end = std::min(text.find(by, begin), text.size());
      out.push_back(text.substr(begin, end - begin));
      begin = end + 1;
    }
    return out;
  };
  std::vector<std::string> names = split(parts[0], ',');
  std::vector<char*> name_pointers;
  for (std::string& name : names) name_pointers.push_back(name.data());
  std::vector<std::vector<double>> positions;
  std::vector<trajectory_msgs_msg_dds__JointTrajectoryPoint_> points;
  for (std::size_t p = 1; p < parts.size(); ++p) {
    const std::size_t colon = parts[p].find(':');
    positions.emplace_back();
    for (const std::string& v : split(parts[p].substr(colon + 1), ',')) {
      positions.back().push_back(std::atof(v.c_str()));
    }
  }
  for (std::size_t p = 0; p < positions.size(); ++p) {
    trajectory_msgs_msg_dds__JointTrajectoryPoint_ point{};
    const auto n = static_cast<std::uint32_t>(positions[p].size());
    point.positions_ = {n, n, positions[p].data(), false};
    const double time_s = std::atof(parts[p + 1].substr(0, parts[p + 1].find(':')).c_str());
    point.time_from_start_.sec_ = static_cast<std::int32_t>(time_s);
    point.time_from_start_.nanosec_ =
        static_cast<std::uint32_t>(std::llround((time_s - std::floor(time_s)) * 1e9));
    points.push_back(point);
  }
  const dds_entity_t writer =
      ReliableWriter(participant, &trajectory_msgs_msg_dds__JointTrajectory__desc, topic_name);
  if (writer < 0) return 1;
  char frame[] = "";
  trajectory_msgs_msg_dds__JointTrajectory_ msg{};
  msg.header_.frame_id_ = frame;
  const auto num_names = static_cast<std::uint32_t>(names.size());
  const auto num_points = static_cast<std::uint32_t>(points.size());
  msg.joint_names_ = {num_names, num_names, name_pointers.data(), false};
  msg.points_ = {num_points, num_points, points.data(), false};
  return WriteOnceMatched(writer, topic_name, &msg, timeout_s);
}

int PublishPoint(dds_entity_t participant, const std::string& topic_name, const double (&p)[3],
                 std::string frame, double timeout_s) {
  const dds_entity_t writer =
      ReliableWriter(participant, &geometry_msgs_msg_dds__PointStamped__desc, topic_name);
  if (writer < 0) return 1;
  geometry_msgs_msg_dds__PointStamped_ sample{};
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  sample.header_.stamp_.sec_ =
      static_cast<std::int32_t>(std::chrono::duration_cast<std::chrono::seconds>(now).count());
  sample.header_.frame_id_ = frame.data();
  sample.point_ = {p[0], p[1], p[2]};
  return WriteOnceMatched(writer, topic_name, &sample, timeout_s);
}

}  // namespace

int main(int argc, char** argv) {
  int domain = 0, count = 1;
  double timeout_s = 10.0;
  bool reliable = true;
  std::string topic, type;
  std::string frame = "root";
  bool publish = false;
  std::string trajectory;
  double point[3] = {0, 0, 0};
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const char* value = i + 1 < argc ? argv[i + 1] : "";
    bool takes_value = true;
    if (arg == "--domain") {
      domain = std::atoi(value);
    } else if (arg == "--topic") {
      topic = value;
    } else if (arg == "--type") {
      type = value;
    } else if (arg == "--count") {
      count = std::atoi(value);
    } else if (arg == "--timeout-s") {
      timeout_s = std::atof(value);
    } else if (arg == "--frame") {
      frame = value;
    } else if (arg == "--publish-point") {
      publish = std::sscanf(value, "%lf,%lf,%lf", &point[0], &point[1], &point[2]) == 3;
      if (!publish) {
        std::fprintf(stderr, "ros_listener: --publish-point X,Y,Z\n");
        return 2;
      }
    } else if (arg == "--publish-trajectory") {
      trajectory = value;
    } else if (arg == "--best-effort") {
      reliable = false;
      takes_value = false;
    } else {
      std::fprintf(stderr, "ros_listener: unknown argument %s\n", arg.c_str());
      return 2;
    }
    if (takes_value) ++i;
  }
  const dds_entity_t participant =
      dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  if (participant < 0) {
    std::fprintf(stderr, "ros_listener: participant: %s\n", dds_strretcode(participant));
    return 1;
  }
  int status = 2;
  if (publish) {
    status = PublishPoint(participant, topic, point, frame, timeout_s);
  } else if (!trajectory.empty()) {
    status = PublishTrajectory(participant, topic, trajectory, timeout_s);
  } else if (type == "joint_states") {
    status = Listen<sensor_msgs_msg_dds__JointState_>(
        participant, &sensor_msgs_msg_dds__JointState__desc, topic, reliable, count, timeout_s);
  } else if (type == "string") {
    status = Listen<std_msgs_msg_dds__String_>(participant, &std_msgs_msg_dds__String__desc, topic,
                                               reliable, count, timeout_s);
  } else if (type == "point") {
    status = Listen<geometry_msgs_msg_dds__PointStamped_>(
        participant, &geometry_msgs_msg_dds__PointStamped__desc, topic, reliable, count, timeout_s);
  } else {
    std::fprintf(stderr, "ros_listener: --type joint_states|string|point\n");
  }
  dds_delete(participant);
  return status;
}
