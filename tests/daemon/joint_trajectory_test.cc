// `trajectory`'s checks (joint_trajectory_controller's rules, against the groups and the
// set-point limits) and the path the loop follows between the points.

#include "apps/cubreachd/joint_trajectory.h"

#include <gtest/gtest.h>

#include <vector>

#include "hal/fake/fake_robot.h"

namespace cubreach::daemon {
namespace {

struct Groups {
  hal::fake::FakeRobot robot{hal::fake::FakeRobotOptions{}};
  std::vector<hal::JointGroup*> groups;
  Groups() {
    for (const std::string& name : robot.joint_group_names()) {
      groups.push_back(robot.joint_group(name));
    }
  }
  std::string Check(const std::vector<std::string>& names,
                    const std::vector<TrajectoryPoint>& points, TrajectoryGoal* goal = nullptr,
                    double start_in_s = 0.0) {
    Request request;
    request.command = Command::kTrajectory;
    request.joint_names = names;
    request.points = points;
    request.start_in_s = start_in_s;
    TrajectoryGoal scratch;
    return ValidateTrajectory(request, groups, control::SetpointLimiterConfig{},
                              goal != nullptr ? goal : &scratch);
  }
};

TEST(JointTrajectory, AValidOneBecomesItsGroupsJointsTimesAndPositions) {
  Groups g;
  TrajectoryGoal goal;
  ASSERT_EQ(g.Check({"right_arm_3", "right_arm_1"},
                    {{{0.1, 0.2}, {}, 0.5}, {{0.3, 0.4}, {0, 0}, 2.0}}, &goal),
            "");
  EXPECT_EQ(g.groups[goal.group]->name(), "right_arm");
  ASSERT_EQ(goal.num_joints, 2u);
  EXPECT_EQ(goal.joints[0], 3u);
  EXPECT_EQ(goal.joints[1], 1u);
  ASSERT_EQ(goal.num_points, 2u);
  EXPECT_EQ(goal.time_s[1], 2.0);
  EXPECT_EQ(goal.positions[1][0], 0.3);
}

TEST(JointTrajectory, EachRuleOfTheControllersIsCheckedAndSaysWhy) {
  Groups g;
  const std::vector<TrajectoryPoint> one{{{0.1}, {}, 1.0}};
  EXPECT_EQ(g.Check({}, one), "no joint_names");
  EXPECT_EQ(g.Check({"right_arm_0", "right_arm_0"}, {{{0.1, 0.1}, {}, 1.0}}),
            "joint 'right_arm_0' is named twice");
  EXPECT_EQ(g.Check({"elbow"}, one), "no joint group has a joint 'elbow'");
  EXPECT_EQ(g.Check({"right_arm_0"}, {}), "no points");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{0.1, 0.2}, {}, 1.0}}), "point 0: 2 positions for 1 joints");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {1.0, 2.0}, 1.0}}),
            "point 0: 2 velocities for 1 joints");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{std::nan("")}, {}, 1.0}}),
            "point 0: a value is not finite");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {}, 0.0}}),
            "point 0 at 0 s: the first point must come after the start");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {}, 1.0}, {{0.2}, {}, 1.0}}),
            "point 1 at 1 s: times must increase strictly (point 0 at 1 s)");
  EXPECT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {}, 1.0}, {{0.2}, {0.1}, 2.0}}),
            "the last point's velocities are not zero: a trajectory ends at rest");
  std::vector<TrajectoryPoint> many;
  for (std::size_t p = 0; p <= kMaxTrajectoryPoints; ++p) {
    many.push_back({{0.1}, {}, 0.1 * static_cast<double>(p + 1)});
  }
  EXPECT_EQ(g.Check({"right_arm_0"}, many), "65 points; at most 64");
  EXPECT_EQ(g.Check({"right_arm_0"}, one, nullptr, 61.0), "it starts in 61 s; at most 60 s ahead");
  EXPECT_EQ(g.Check({"right_arm_0"}, one, nullptr, -1.5), "it ended 0.5 s ago");
}

TEST(JointTrajectory, AStartLaterOrEarlierAndVelocitiesOnlyWhenEveryPointHasThem) {
  Groups g;
  TrajectoryGoal goal;
  ASSERT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {0.2}, 1.0}, {{0.3}, {0.0}, 2.0}}, &goal, -0.5), "");
  EXPECT_TRUE(goal.has_velocities);
  EXPECT_EQ(goal.velocities[0][0], 0.2);
  EXPECT_EQ(goal.start_in_s, -0.5) << "taken up half a second along";
  ASSERT_EQ(g.Check({"right_arm_0"}, {{{0.1}, {}, 1.0}, {{0.3}, {0.0}, 2.0}}, &goal, 3.0), "");
  EXPECT_FALSE(goal.has_velocities) << "point 0 has none: linear";
  EXPECT_EQ(goal.start_in_s, 3.0);
}

TEST(JointTrajectory, ThePathIsLinearBetweenThePointsFromWhereTheJointWas) {
  TrajectoryGoal goal;
  goal.num_joints = 1;
  goal.num_points = 2;
  goal.time_s = {1.0, 3.0};
  goal.positions[0][0] = 1.0;
  goal.positions[1][0] = -1.0;
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 0.0), 0.5);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 0.5), 0.75);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 2.0), 0.0);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 3.0), -1.0);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, 10.0), -1.0);
  EXPECT_DOUBLE_EQ(TrajectoryPosition(goal, 0, 0.5, -2.0), 0.5) << "before its start";
}

// With velocities at every point the path is the cubic through each segment's end positions
// and velocities: it passes each point at its time with its velocity (here by finite
// differences), from rest where the joint was.
TEST(JointTrajectory, WithVelocitiesThePathPassesEachPointAtItsVelocity) {
  TrajectoryGoal goal;
  goal.num_joints = 1;
  goal.num_points = 3;
  goal.has_velocities = true;
  goal.time_s = {1.0, 2.0, 4.0};
  goal.positions[0][0] = 1.0;
  goal.positions[1][0] = 1.5;
  goal.positions[2][0] = 0.0;
  goal.velocities[0][0] = 0.8;
  goal.velocities[1][0] = -0.3;
  goal.velocities[2][0] = 0.0;
  const auto q = [&](double t) { return TrajectoryPosition(goal, 0, 0.2, t); };
  const auto v = [&](double t) { return (q(t + 1e-6) - q(t - 1e-6)) / 2e-6; };
  EXPECT_DOUBLE_EQ(q(0.0), 0.2);
  EXPECT_NEAR(v(1e-4), 0.0, 1e-3) << "from rest";
  for (std::size_t p = 0; p < 3; ++p) {
    EXPECT_NEAR(q(goal.time_s[p]), goal.positions[p][0], 1e-12) << p;
    if (p < 2) {
      EXPECT_NEAR(v(goal.time_s[p]), goal.velocities[p][0], 1e-5) << p;
    }
  }
  EXPECT_NEAR(v(4.0 - 1e-4), 0.0, 1e-3) << "at rest at the end";
  // A cubic's mid-point: the mean of its ends plus h (v0 − v1) / 8; the line's would be 1.25.
  EXPECT_NEAR(q(1.5), 1.25 + 1.0 * (0.8 - -0.3) / 8, 1e-12);
  EXPECT_DOUBLE_EQ(q(5.0), 0.0);
}

}  // namespace
}  // namespace cubreach::daemon
