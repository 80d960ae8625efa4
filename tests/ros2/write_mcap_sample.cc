// Writes an MCAP file with several messages of each ROS 2 type of ros2/messages.h, and a JSON
// file of what each message holds (its values and its CDR bytes), for tests/ros2/node's check
// with tools we did not write (@mcap/core, @foxglove/rosmsg2-serialization).
//
//   write_mcap_sample OUT.mcap OUT.json
#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "ros2/cdr.h"
#include "ros2/mcap_writer.h"
#include "ros2/message_types.h"

namespace cubreach::ros2 {
namespace {

using nlohmann::json;

json ToJson(const Time& t) {
  return {{"sec", t.sec}, {"nanosec", t.nanosec}};
}
json ToJson(const Duration& t) {
  return {{"sec", t.sec}, {"nanosec", t.nanosec}};
}
json ToJson(const Header& h) {
  return {{"stamp", ToJson(h.stamp)}, {"frame_id", h.frame_id}};
}
json ToJson(const JointState& m) {
  return {{"header", ToJson(m.header)},
          {"name", m.name},
          {"position", m.position},
          {"velocity", m.velocity},
          {"effort", m.effort}};
}
json ToJson(const PointStamped& m) {
  return {{"header", ToJson(m.header)},
          {"point", {{"x", m.point.x}, {"y", m.point.y}, {"z", m.point.z}}}};
}
json ToJson(const Image& m) {
  return {{"header", ToJson(m.header)},
          {"height", m.height},
          {"width", m.width},
          {"encoding", m.encoding},
          {"is_bigendian", m.is_bigendian},
          {"step", m.step},
          {"data", m.data}};
}
json ToJson(const String& m) {
  return {{"data", m.data}};
}
json ToJson(const JointTrajectory& m) {
  json points = json::array();
  for (const JointTrajectoryPoint& p : m.points) {
    points.push_back({{"positions", p.positions},
                      {"velocities", p.velocities},
                      {"accelerations", p.accelerations},
                      {"effort", p.effort},
                      {"time_from_start", ToJson(p.time_from_start)}});
  }
  return {{"header", ToJson(m.header)}, {"joint_names", m.joint_names}, {"points", points}};
}
json ToJson(const Float64MultiArray& m) {
  json dims = json::array();
  for (const MultiArrayDimension& d : m.layout.dim) {
    dims.push_back({{"label", d.label}, {"size", d.size}, {"stride", d.stride}});
  }
  return {{"layout", {{"dim", dims}, {"data_offset", m.layout.data_offset}}}, {"data", m.data}};
}

std::string Hex(const std::vector<std::uint8_t>& bytes) {
  std::string out;
  for (const std::uint8_t b : bytes) out += fmt::format("{:02x}", b);
  return out;
}

class Sample {
 public:
  explicit Sample(const std::string& path) : writer_(path, {.chunk_size = 4096}) {}

  template <class T>
  std::uint16_t Channel(const std::string& topic, bool reliable, int depth) {
    const MessageType& type = TypeOf<T>();
    const std::uint16_t id =
        writer_.AddChannel(topic, writer_.AddSchema(type),
                           {{"offered_qos_profiles", OfferedQosYaml(reliable, depth)}});
    types_[id] = std::string(type.ros_name);
    topics_[id] = topic;
    return id;
  }

  template <class T>
  void Write(std::uint16_t channel, const T& msg) {
    Encode(msg, &buffer_);
    const std::int64_t log_time = 1'700'000'000'000'000'000LL + 1'000'000LL * count_;
    const std::int64_t publish_time = log_time - 250'000;
    const std::uint32_t sequence = sequences_[channel]++;
    writer_.Write(channel, sequence, log_time, publish_time, buffer_);
    messages_.push_back({{"topic", topics_[channel]},
                         {"type", types_[channel]},
                         {"sequence", sequence},
                         {"log_time_ns", std::to_string(log_time)},
                         {"publish_time_ns", std::to_string(publish_time)},
                         {"cdr_hex", Hex(buffer_)},
                         {"value", ToJson(msg)}});
    ++count_;
  }

  json Finish() {
    writer_.Finish();
    return {{"chunk_count", writer_.chunk_count()}, {"messages", messages_}};
  }

 private:
  McapWriter writer_;
  std::vector<std::uint8_t> buffer_;
  std::map<std::uint16_t, std::string> types_;
  std::map<std::uint16_t, std::string> topics_;
  std::map<std::uint16_t, std::uint32_t> sequences_;
  json messages_ = json::array();
  int count_{0};
};

int Run(const std::string& mcap_path, const std::string& json_path) {
  Sample sample(mcap_path);
  const auto joints = sample.Channel<JointState>("/joint_states", true, 10);
  const auto target = sample.Channel<PointStamped>("/cubreach/target", true, 10);
  const auto image = sample.Channel<Image>("/cubreach/left/image", true, 1);
  const auto chatter = sample.Channel<String>("/chatter", false, 5);
  const auto trajectory = sample.Channel<JointTrajectory>("/cubreach/joint_trajectory", true, 10);
  const auto commands = sample.Channel<Float64MultiArray>("/commands", true, 10);

  const std::vector<std::string> strings = {"", "hello", "ünïcödé ✓", std::string(300, 'x')};
  for (int i = 0; i < 12; ++i) {
    const double k = i;
    const Header header{
        Time{1'700'000'000 + i, static_cast<std::uint32_t>(i * 77'777'777 % 1'000'000'000)},
        i % 3 == 0 ? "" : "root_link"};
    JointState js;
    js.header = header;
    js.name = {"r_shoulder_pitch", "r_shoulder_roll", "r_elbow"};
    js.position = {0.1 * k, -0.25 - k, 1.5e-3 * k * k};
    if (i % 2 == 0) js.velocity = {1.0 / 3.0, -2.5, 1e300};
    js.effort = i % 4 == 0 ? std::vector<double>{} : std::vector<double>{-1e-310, 0.5, 42.0};
    sample.Write(joints, js);

    sample.Write(target, PointStamped{header, {0.3 + 0.01 * k, -0.1 * k, 0.55}});

    if (i % 4 == 0) {
      Image im;
      im.header = header;
      im.header.frame_id = "left_camera";
      im.height = 3;
      im.width = 4 + i;
      im.encoding = i == 4 ? "mono8" : "rgb8";
      im.is_bigendian = i == 8 ? 1 : 0;
      im.step = (i == 4 ? 1 : 3) * im.width;
      for (std::uint32_t p = 0; p < im.step * im.height; ++p) {
        im.data.push_back(static_cast<std::uint8_t>(p * 7 + i));
      }
      sample.Write(image, im);
    }

    if (i % 3 == 0) sample.Write(chatter, String{strings[static_cast<std::size_t>(i / 3)]});

    if (i % 4 == 1) {
      JointTrajectory t;
      t.header = header;
      t.joint_names = {"r_elbow", "r_wrist_prosup"};
      for (int p = 0; p < i / 3; ++p) {
        JointTrajectoryPoint point;
        point.positions = {0.1 * p, 0.2 * p};
        if (p % 2 == 1) point.velocities = {0.0, -0.5};
        point.accelerations = {};
        point.effort = p == 2 ? std::vector<double>{3.0, 4.0} : std::vector<double>{};
        point.time_from_start = Duration{p, static_cast<std::uint32_t>(p * 250'000'000)};
        t.points.push_back(point);
      }
      sample.Write(trajectory, t);
    }

    if (i % 4 == 2) {
      Float64MultiArray a;
      if (i > 2) a.layout.dim = {{"rows", 2, 6}, {"cols", 3, 3}};
      a.layout.data_offset = static_cast<std::uint32_t>(i / 4);
      for (int d = 0; d < 6; ++d) a.data.push_back(k + 0.125 * d);
      sample.Write(commands, a);
    }
  }
  const json expected = sample.Finish();
  std::ofstream out(json_path);
  out << expected.dump(1) << '\n';
  if (!out) {
    std::cerr << "cannot write " << json_path << '\n';
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace cubreach::ros2

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: write_mcap_sample OUT.mcap OUT.json\n";
    return 2;
  }
  try {
    return cubreach::ros2::Run(argv[1], argv[2]);
  } catch (const std::exception& e) {
    std::cerr << "write_mcap_sample: " << e.what() << '\n';
    return 1;
  }
}
