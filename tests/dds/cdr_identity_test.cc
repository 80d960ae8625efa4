// The bytes cubreach writes into MCAP recordings (ros2/cdr.h) are the bytes Cyclone DDS puts
// on the wire for the same message: each message is written through a real writer, taken
// back serialised by a reader (dds_takecdr) and compared byte for byte with ros2::Encode.

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "dds/participant.h"
#include "ros2/cdr.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "tests/support/dds_loopback.h"

namespace cubreach::dds {
namespace {

using Clock = std::chrono::steady_clock;

// Writes `sample` on a fresh topic and returns the serialised payload a reader received.
std::vector<std::uint8_t> WireBytes(const Participant& participant, const char* topic,
                                    const dds_topic_descriptor_t* descriptor, const void* sample) {
  const Endpoint writer(participant, Endpoint::Kind::kWriter, topic, descriptor, "RIHS01_0",
                        kDefaultQos);
  const Endpoint reader(participant, Endpoint::Kind::kReader, topic, descriptor, "RIHS01_0",
                        kDefaultQos);
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  while (writer.matched() == 0 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(writer.Write(sample), DDS_RETCODE_OK);
  ddsi_serdata* serdata[1] = {nullptr};
  dds_sample_info_t info[1];
  dds_return_t n = 0;
  while (n <= 0 && Clock::now() < deadline) {
    n = dds_takecdr(reader.handle(), serdata, 1, info, 0);
    if (n <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (n != 1) {
    ADD_FAILURE() << "nothing received on " << topic;
    return {};
  }
  std::vector<std::uint8_t> bytes(ddsi_serdata_size(serdata[0]));
  ddsi_serdata_to_ser(serdata[0], 0, bytes.size(), bytes.data());
  ddsi_serdata_unref(serdata[0]);
  return bytes;
}

class CdrIdentity : public ::testing::Test {
 protected:
  static DdsConfig Config() {
    DdsConfig config;
    config.enabled = true;
    config.domain_id = test_support::LockDdsDomain();
    return config;
  }
  Participant participant_{Config()};
};

TEST_F(CdrIdentity, JointStateBytesAreCycloneDdsOnes) {
  ros2::JointState msg;
  msg.header.stamp = {1766700000, 123456789};
  msg.header.frame_id = "";
  msg.name = {"r_shoulder_pitch", "r_elbow", "neck_yaw"};
  msg.position = {-0.5, 1.25, 3.0e-7};
  msg.velocity = {0.0, -2.0, 1e300};
  // effort left empty, as cubreachd publishes it

  std::vector<char*> names;
  for (std::string& name : msg.name) names.push_back(name.data());
  char frame[] = "";
  sensor_msgs_msg_dds__JointState_ sample{};
  sample.header.stamp = {msg.header.stamp.sec, msg.header.stamp.nanosec};
  sample.header.frame_id = frame;
  sample.name = {3, 3, names.data(), false};
  sample.position = {3, 3, msg.position.data(), false};
  sample.velocity = {3, 3, msg.velocity.data(), false};
  sample.effort = {0, 0, nullptr, false};

  const std::vector<std::uint8_t> wire =
      WireBytes(participant_, "test/joint_states", &sensor_msgs_msg_dds__JointState__desc, &sample);
  EXPECT_EQ(ros2::Encode(msg), wire);
}

TEST_F(CdrIdentity, PointStampedAndStringBytesAreCycloneDdsOnes) {
  ros2::PointStamped point;
  point.header.stamp = {7, 8};
  point.header.frame_id = "root";
  point.point = {0.25, -0.125, 0.59};
  char root[] = "root";
  geometry_msgs_msg_dds__PointStamped_ point_sample{};
  point_sample.header.stamp = {7, 8};
  point_sample.header.frame_id = root;
  point_sample.point = {0.25, -0.125, 0.59};
  EXPECT_EQ(ros2::Encode(point),
            WireBytes(participant_, "test/point", &geometry_msgs_msg_dds__PointStamped__desc,
                      &point_sample));

  // Lengths 0 … 4 cover every padding a string can leave before the end.
  for (const std::string text : {"", "a", "ab", "abc", "abcd", "{\"state\":\"IDLE\"}"}) {
    ros2::String string{text};
    std::string copy = text;
    std_msgs_msg_dds__String_ string_sample{copy.data()};
    EXPECT_EQ(ros2::Encode(string),
              WireBytes(participant_, ("test/string" + std::to_string(text.size())).c_str(),
                        &std_msgs_msg_dds__String__desc, &string_sample))
        << "'" << text << "'";
  }
}

}  // namespace
}  // namespace cubreach::dds
