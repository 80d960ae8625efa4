#include "hal/backend_registry.h"

#include <gtest/gtest.h>

#include "hal/fake/fake_robot.h"

namespace cubreach::hal {
namespace {

struct Selection {
  BackendSelection robot{};
};

}  // namespace
}  // namespace cubreach::hal

namespace cubreach::config {
template <>
struct Schema<hal::Selection> {
  static void Describe(Fields<hal::Selection>* f) { f->Add("robot", &hal::Selection::robot, "Robot"); }
};
}  // namespace cubreach::config

namespace cubreach::hal {
namespace {

TEST(BackendRegistry, CreatesTheSelectedBackendWithItsOptions) {
  fake::RegisterBackend();
  ASSERT_TRUE(Robots().Has("fake"));
  const Selection s = config::LoadString<Selection>(
      "robot:\n  backend: fake\n  options:\n    groups:\n      right_arm: {num_joints: 7}\n      "
      "head: {num_joints: 6}\n    cameras: false\n",
      "robot.yaml");
  std::unique_ptr<Robot> robot = Robots().Create(s.robot);
  ASSERT_NE(robot, nullptr);
  EXPECT_EQ(robot->backend(), "fake");
  ASSERT_NE(robot->joint_group(kRightArm), nullptr);
  EXPECT_EQ(robot->joint_group(kRightArm)->num_joints(), 7u);
  EXPECT_EQ(robot->joint_group(kHead)->num_joints(), 6u);
  EXPECT_EQ(robot->joint_group("left_leg"), nullptr);
  EXPECT_EQ(robot->cameras(), nullptr);
}

TEST(BackendRegistry, UnknownNameListsTheKnownOnesAtTheRightPlace) {
  fake::RegisterBackend();
  const Selection s = config::LoadString<Selection>("robot:\n  backend: icub\n", "robot.yaml");
  try {
    (void)Robots().Create(s.robot);
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "robot.yaml");
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key(), "robot.backend");
    EXPECT_NE(e.message().find("unknown backend 'icub'; known: fake"), std::string::npos) << e.what();
  }
}

TEST(BackendRegistry, BadOptionsAreReportedInsideTheSection) {
  fake::RegisterBackend();
  const Selection s = config::LoadString<Selection>(
      "robot:\n  backend: fake\n  options:\n    grups: {}\n", "robot.yaml");
  try {
    (void)Robots().Check(s.robot);
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 4);
    EXPECT_EQ(e.key(), "robot.options.grups");
  }
}

TEST(BackendRegistry, RegisteringANewBackendMakesItCreatable) {
  struct Options {
    int joints{2};
  };
  RobotRegistry registry;
  RobotRegistry::Entry entry;
  entry.name = "test";
  entry.create = [](const config::Section&) {
    auto robot = std::make_unique<Robot>("test");
    robot->AddJointGroup(std::make_unique<fake::FakeJointGroup>("arm", fake::FakeGroupOptions{3}));
    return robot;
  };
  entry.check = [](const config::Section&) { return std::string("{}"); };
  registry.Register(entry);
  BackendSelection selection;
  selection.backend = "test";
  EXPECT_EQ(registry.Create(selection)->joint_group("arm")->num_joints(), 3u);
  EXPECT_EQ(registry.names(), std::vector<std::string>{"test"});
}

}  // namespace
}  // namespace cubreach::hal
