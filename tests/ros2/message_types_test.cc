#include "ros2/message_types.h"

#include <gtest/gtest.h>

#include <string>

namespace cubreach::ros2 {
namespace {

GTEST_TEST(MessageTypes, NamesFollowRmwsMangling) {
  for (const MessageType* type : AllMessageTypes()) {
    // "pkg/msg/Name" is "pkg::msg::dds_::Name_" on DDS (rmw_cyclonedds create_type_name).
    std::string expected(type->ros_name);
    const std::size_t slash = expected.rfind('/');
    expected = expected.substr(0, slash) + "/dds_/" + expected.substr(slash + 1) + "_";
    for (std::size_t at = expected.find('/'); at != std::string::npos; at = expected.find('/')) {
      expected.replace(at, 1, "::");
    }
    EXPECT_EQ(type->dds_name, expected);
    EXPECT_EQ(type->type_hash.substr(0, 7), "RIHS01_");
    EXPECT_EQ(type->type_hash.size(), 7u + 64u);
  }
  EXPECT_EQ(TypeOf<JointState>().dds_name, "sensor_msgs::msg::dds_::JointState_");
  EXPECT_EQ(AllMessageTypes().size(), 13u);
}

GTEST_TEST(MessageTypes, DefinitionsListEachDependencyOnce) {
  const std::string separator(80, '=');
  EXPECT_EQ(TypeOf<PointStamped>().definition,
            "std_msgs/Header header\nPoint point\n" + separator +
                "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" +
                separator + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n" +
                separator + "\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n");
  EXPECT_EQ(TypeOf<String>().definition, "string data\n");
  const std::string trajectory(TypeOf<JointTrajectory>().definition);
  for (const char* dependency :
       {"MSG: std_msgs/Header\n", "MSG: builtin_interfaces/Time\n",
        "MSG: trajectory_msgs/JointTrajectoryPoint\n", "MSG: builtin_interfaces/Duration\n"}) {
    const std::size_t at = trajectory.find(dependency);
    ASSERT_NE(at, std::string::npos) << dependency;
    EXPECT_EQ(trajectory.find(dependency, at + 1), std::string::npos) << dependency;
    EXPECT_EQ(trajectory.substr(at - 81, 81), separator + "\n");
  }
}

GTEST_TEST(MessageTypes, TypeHashUserData) {
  EXPECT_EQ(TypeHashUserData(TypeOf<JointState>()),
            "typehash=RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e;");
}

}  // namespace
}  // namespace cubreach::ros2
