// The `dds` section: its checks name file, line and key; the names and the Cyclone
// configuration it makes; a participant with the defaults stays on loopback and its writer
// and reader meet.

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>

#include "apps/common/daemon_config.h"
#include "dds/dds_config.h"
#include "dds/participant.h"
#include "ros_types.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/temp_dir.h"

namespace cubreach::dds {
namespace {

TEST(DdsConfig, IsOffByDefaultAndKeepsTrafficOnLoopback) {
  const DdsConfig config;
  EXPECT_FALSE(config.enabled);
  EXPECT_FALSE(Publishes(config, kJointStatesTopic));
  const std::string xml = CycloneConfigXml(config);
  EXPECT_NE(xml.find(R"(<NetworkInterface name="lo"/>)"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos) << xml;
  EXPECT_NE(xml.find(R"(<Peer address="127.0.0.1"/>)"), std::string::npos) << xml;
  DdsConfig by_address;
  by_address.interface = "192.168.1.10";
  EXPECT_NE(CycloneConfigXml(by_address).find(R"(<NetworkInterface address="192.168.1.10"/>)"),
            std::string::npos);
}

TEST(DdsConfig, TopicNamesAreRmwCycloneDdsOnes) {
  EXPECT_EQ(RosTopicName("", "joint_states"), "rt/joint_states");
  EXPECT_EQ(RosTopicName("icub", "cubreach/ball"), "rt/icub/cubreach/ball");
  EXPECT_EQ(RosTopicName("/icub/", "/joint_states"), "rt/icub/joint_states");
  EXPECT_EQ(RosTopicName("a//b", "c"), "rt/a/b/c");
}

TEST(DdsConfig, ABadSectionNamesFileLineAndKey) {
  app::RegisterBackends();
  const std::filesystem::path dir = test_support::FreshTempDir("dds", "config");
  const auto load = [&](const std::string& section) -> std::string {
    const std::filesystem::path file = dir / "d.yaml";
    std::ofstream(file) << "robot:\n  backend: fake\n  options:\n    groups:\n"
                           "      right_arm: {num_joints: 7}\n"
                        << section;
    try {
      (void)app::LoadDaemonConfig(file);
    } catch (const config::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  const std::string unknown_topic =
      load("dds:\n  enabled: true\n  topics: [joint_states, odometry]\n");
  EXPECT_NE(unknown_topic.find("d.yaml:8:"), std::string::npos) << unknown_topic;
  EXPECT_NE(unknown_topic.find("dds.topics: unknown topic 'odometry'"), std::string::npos)
      << unknown_topic;
  const std::string xml = load("dds:\n  interface: 'lo\"/><x'\n");
  EXPECT_NE(xml.find("d.yaml:7:"), std::string::npos) << xml;
  EXPECT_NE(xml.find("dds.interface"), std::string::npos) << xml;
  EXPECT_NE(load("dds:\n  domain_id: 300\n").find("dds.domain_id"), std::string::npos);
  EXPECT_NE(load("dds:\n  topic_prefix: 'a b'\n").find("dds.topic_prefix"), std::string::npos);
  EXPECT_EQ(load("dds:\n  enabled: true\n  topic_prefix: icub\n"), "");
}

TEST(DdsParticipant, AWriterAndAReaderOfOneTopicMeetOnLoopback) {
  DdsConfig config;
  config.enabled = true;
  config.domain_id = test_support::LockDdsDomain();
  const Participant participant(config);
  const Endpoint writer(participant, Endpoint::Kind::kWriter, "test/points",
                        &geometry_msgs_msg_dds__PointStamped__desc, "RIHS01_0", kDefaultQos);
  const Endpoint reader(participant, Endpoint::Kind::kReader, "test/points",
                        &geometry_msgs_msg_dds__PointStamped__desc, "RIHS01_0", kDefaultQos);
  EXPECT_EQ(writer.topic_name(), "rt/test/points");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while ((writer.matched() == 0 || reader.matched() == 0) &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(writer.matched(), 1u);
  char frame[] = "root";
  geometry_msgs_msg_dds__PointStamped_ sample{};
  sample.header.frame_id = frame;
  sample.point = {0.25, -0.125, 0.5};
  ASSERT_EQ(writer.Write(&sample), DDS_RETCODE_OK);
  void* received[1] = {nullptr};
  dds_sample_info_t info[1];
  dds_return_t n = 0;
  while (n <= 0 && std::chrono::steady_clock::now() < deadline) {
    n = dds_take(reader.handle(), received, info, 1, 1);
    if (n <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(n, 1);
  const auto* point = static_cast<const geometry_msgs_msg_dds__PointStamped_*>(received[0]);
  EXPECT_EQ(point->point.y, -0.125);
  EXPECT_STREQ(point->header.frame_id, "root");
  dds_return_loan(reader.handle(), received, n);
}

}  // namespace
}  // namespace cubreach::dds
