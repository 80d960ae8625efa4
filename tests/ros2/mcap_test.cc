#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "ros2/cdr.h"
#include "ros2/mcap_reader.h"
#include "ros2/mcap_writer.h"
#include "ros2/message_types.h"
#include "tests/support/error_of.h"
#include "tests/support/temp_dir.h"

namespace cubreach::ros2 {
namespace {

namespace fs = std::filesystem;
using test_support::ErrorOf;

std::string TestName() {
  return ::testing::UnitTest::GetInstance()->current_test_info()->name();
}

JointState JointStateAt(int i) {
  JointState m;
  m.header.stamp = TimeFromNanos(1'000'000'000LL * i + 7);
  m.header.frame_id = "root";
  m.name = {"r_shoulder_pitch", "r_elbow"};
  m.position = {0.01 * i, -0.02 * i};
  m.velocity = {1.0, 2.0};
  return m;
}

/// Writes `n` JointStates and `n` PointStampeds alternately, 1 ms apart.
void WriteSample(const fs::path& path, int n, std::size_t chunk_size) {
  McapWriter writer(path, {.chunk_size = chunk_size});
  const std::uint16_t js = writer.AddSchema(TypeOf<JointState>());
  const std::uint16_t ps = writer.AddSchema(TypeOf<PointStamped>());
  EXPECT_EQ(writer.AddSchema(TypeOf<JointState>()), js);
  const std::uint16_t joints =
      writer.AddChannel("/joint_states", js, {{"offered_qos_profiles", OfferedQosYaml(true, 10)}});
  const std::uint16_t target = writer.AddChannel(
      "/cubreach/target", ps, {{"offered_qos_profiles", OfferedQosYaml(false, 1)}});
  std::vector<std::uint8_t> buffer;
  for (int i = 0; i < n; ++i) {
    const std::int64_t t = 1'000'000'000LL + 1'000'000LL * i;
    Encode(JointStateAt(i), &buffer);
    writer.Write(joints, static_cast<std::uint32_t>(i), t, t - 5, buffer);
    Encode(PointStamped{{TimeFromNanos(t), "world"}, {0.1 * i, 0.2, 0.3}}, &buffer);
    writer.Write(target, static_cast<std::uint32_t>(i), t + 1, t + 1, buffer);
  }
  writer.Finish();
}

GTEST_TEST(Mcap, WriterToReaderRoundTrip) {
  const fs::path dir = test_support::FreshTempDir("ros2-mcap", TestName());
  const fs::path path = dir / "run.mcap";
  WriteSample(path, 50, 2048);

  const McapReader reader(path);
  EXPECT_EQ(reader.profile(), "ros2");
  EXPECT_EQ(reader.library(), "cubreach");
  ASSERT_EQ(reader.schemas().size(), 2u);
  EXPECT_EQ(reader.schemas().at(1).name, "sensor_msgs/msg/JointState");
  EXPECT_EQ(reader.schemas().at(1).encoding, "ros2msg");
  EXPECT_EQ(reader.schemas().at(1).data, TypeOf<JointState>().definition);
  EXPECT_EQ(reader.schemas().at(2).name, "geometry_msgs/msg/PointStamped");
  ASSERT_EQ(reader.channels().size(), 2u);
  EXPECT_EQ(reader.channels().at(1).topic, "/joint_states");
  EXPECT_EQ(reader.channels().at(1).message_encoding, "cdr");
  EXPECT_EQ(reader.channels().at(1).metadata.at("offered_qos_profiles"), OfferedQosYaml(true, 10));
  EXPECT_EQ(reader.channels().at(2).schema_id, 2);

  const McapStatistics& stats = reader.statistics();
  EXPECT_EQ(stats.message_count, 100u);
  EXPECT_EQ(stats.schema_count, 2);
  EXPECT_EQ(stats.channel_count, 2u);
  EXPECT_GT(stats.chunk_count, 3u);  // 2 KiB chunks
  EXPECT_EQ(stats.chunk_count, reader.chunk_index_count());
  EXPECT_EQ(stats.message_start_time, 1'000'000'000u);
  EXPECT_EQ(stats.message_end_time, 1'000'000'000u + 49'000'000u + 1u);
  EXPECT_EQ(stats.channel_message_counts,
            (std::map<std::uint16_t, std::uint64_t>{{1, 50}, {2, 50}}));

  int joints = 0;
  int targets = 0;
  std::uint64_t last_time = 0;
  reader.ReadMessages([&](const McapMessage& m) {
    EXPECT_GE(m.log_time_ns, last_time);
    last_time = m.log_time_ns;
    if (m.channel->topic == "/joint_states") {
      EXPECT_EQ(m.schema->name, "sensor_msgs/msg/JointState");
      EXPECT_EQ(Decode<JointState>(m.data), JointStateAt(joints));
      EXPECT_EQ(m.sequence, static_cast<std::uint32_t>(joints));
      EXPECT_EQ(m.publish_time_ns, m.log_time_ns - 5);
      ++joints;
    } else {
      EXPECT_EQ(Decode<PointStamped>(m.data).point.x, 0.1 * targets);
      ++targets;
    }
  });
  EXPECT_EQ(joints, 50);
  EXPECT_EQ(targets, 50);
}

GTEST_TEST(Mcap, EveryFlippedByteIsDetected) {
  const fs::path dir = test_support::FreshTempDir("ros2-mcap", TestName());
  const fs::path path = dir / "small.mcap";
  WriteSample(path, 3, 400);
  std::vector<char> original;
  {
    std::ifstream in(path, std::ios::binary);
    original.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_GT(original.size(), 1000u);
  // Each byte flipped in place and back (rewriting the whole file each time would make ext4
  // flush it at every close: seconds).
  const fs::path flipped = dir / "flipped.mcap";
  fs::copy_file(path, flipped);
  std::fstream file(flipped, std::ios::binary | std::ios::in | std::ios::out);
  for (std::size_t i = 0; i < original.size(); ++i) {
    const auto put = [&](char c) {
      file.seekp(static_cast<std::streamoff>(i));
      file.put(c);
      file.flush();
    };
    put(static_cast<char>(original[i] ^ 0x10));
    EXPECT_THROW(
        {
          const McapReader reader(flipped);
          reader.ReadMessages([](const McapMessage&) {});
        },
        McapError)
        << "byte " << i << " of " << original.size();
    put(original[i]);
  }
  file.close();
  int messages = 0;
  McapReader(flipped).ReadMessages([&](const McapMessage&) { ++messages; });
  EXPECT_EQ(messages, 6);  // every byte restored
}

GTEST_TEST(Mcap, ErrorsNameTheFileAndOffset) {
  const fs::path dir = test_support::FreshTempDir("ros2-mcap", TestName());
  const fs::path path = dir / "a.mcap";
  WriteSample(path, 3, 1 << 20);
  fs::resize_file(path, fs::file_size(path) - 1);
  EXPECT_EQ(ErrorOf([&] { McapReader r(path); }),
            path.string() + ": offset " + std::to_string(fs::file_size(path) - 8) +
                ": no MCAP magic at the end (an unfinished file?)");
  EXPECT_THROW(McapReader(dir / "missing.mcap"), std::system_error);
}

GTEST_TEST(Mcap, TheFileHasItsFinalNameOnlyAfterFinish) {
  const fs::path dir = test_support::FreshTempDir("ros2-mcap", TestName());
  const fs::path path = dir / "run.mcap";
  {
    McapWriter writer(path);
    const std::uint16_t schema = writer.AddSchema(TypeOf<String>());
    const std::uint16_t channel = writer.AddChannel("/chatter", schema, {});
    writer.Write(channel, 0, 10, 10, Encode(String{"hello"}));
    EXPECT_FALSE(fs::exists(path));
    EXPECT_TRUE(fs::exists(dir / "run.mcap.partial"));
    writer.Finish();
    EXPECT_TRUE(fs::exists(path));
    EXPECT_FALSE(fs::exists(dir / "run.mcap.partial"));
    EXPECT_THROW(writer.Write(channel, 1, 11, 11, Encode(String{"late"})), std::logic_error);
  }
  {
    // Abandoned: stays .partial, and is refused by the reader.
    McapWriter writer(dir / "abandoned.mcap");
    writer.AddSchema(TypeOf<String>());
  }
  EXPECT_FALSE(fs::exists(dir / "abandoned.mcap"));
  EXPECT_THROW(McapReader(dir / "abandoned.mcap.partial"), McapError);
  // A .partial already there is not overwritten.
  EXPECT_NE(ErrorOf([&] {
              McapWriter w(dir / "abandoned.mcap");
            }).find("cannot create '" + (dir / "abandoned.mcap.partial").string() + "'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { McapWriter w(dir / "no" / "such.mcap"); }).find("no/such.mcap.partial"),
            std::string::npos);
}

GTEST_TEST(Mcap, LogTimesNeverDecreaseInsideAChunk) {
  const fs::path dir = test_support::FreshTempDir("ros2-mcap", TestName());
  McapWriter writer(dir / "t.mcap");
  const std::uint16_t channel = writer.AddChannel("/s", writer.AddSchema(TypeOf<String>()), {});
  EXPECT_THROW(writer.Write(channel + 1, 0, 1, 1, Encode(String{})), std::invalid_argument);
  EXPECT_THROW(writer.Write(channel, 0, -1, 1, Encode(String{})), std::invalid_argument);
  EXPECT_THROW(writer.AddChannel("/x", 9, {}), std::invalid_argument);
  writer.Write(channel, 0, 100, 100, Encode(String{"a"}));
  writer.Write(channel, 1, 100, 100, Encode(String{"b"}));
  EXPECT_EQ(writer.chunk_count(), 0u);
  writer.Write(channel, 2, 50, 50, Encode(String{"c"}));  // earlier: a new chunk
  EXPECT_EQ(writer.chunk_count(), 1u);
  writer.Finish();
  EXPECT_EQ(writer.chunk_count(), 2u);
  const McapReader reader(dir / "t.mcap");
  EXPECT_EQ(reader.statistics().message_start_time, 50u);
  EXPECT_EQ(reader.statistics().message_end_time, 100u);
  std::string order;
  reader.ReadMessages([&](const McapMessage& m) { order += Decode<String>(m.data).data; });
  EXPECT_EQ(order, "abc");
}

GTEST_TEST(Mcap, OfferedQosYamlIsRosbag2s) {
  EXPECT_EQ(OfferedQosYaml(true, 10),
            "- history: keep_last\n"
            "  depth: 10\n"
            "  reliability: reliable\n"
            "  durability: volatile\n"
            "  deadline:\n"
            "    sec: 9223372036\n"
            "    nsec: 854775807\n"
            "  lifespan:\n"
            "    sec: 9223372036\n"
            "    nsec: 854775807\n"
            "  liveliness: automatic\n"
            "  liveliness_lease_duration:\n"
            "    sec: 9223372036\n"
            "    nsec: 854775807\n"
            "  avoid_ros_namespace_conventions: false\n");
  EXPECT_NE(OfferedQosYaml(false, 1).find("reliability: best_effort\n"), std::string::npos);
  // rosbag2 reads it with yaml-cpp: a list of one profile.
  const YAML::Node profiles = YAML::Load(OfferedQosYaml(false, 1));
  ASSERT_TRUE(profiles.IsSequence());
  ASSERT_EQ(profiles.size(), 1u);
  EXPECT_EQ(profiles[0]["depth"].as<int>(), 1);
  EXPECT_EQ(profiles[0]["reliability"].as<std::string>(), "best_effort");
  EXPECT_EQ(profiles[0]["deadline"]["nsec"].as<std::uint64_t>(), 854775807u);
  EXPECT_FALSE(profiles[0]["avoid_ros_namespace_conventions"].as<bool>());
}

}  // namespace
}  // namespace cubreach::ros2
