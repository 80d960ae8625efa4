#include "apps/cubreachd/protocol.h"

#include <gtest/gtest.h>

#include <string>

namespace cubreach::daemon {
namespace {

Request Parse(std::string_view line) {
  auto parsed = ParseRequest(line);
  if (auto* error = std::get_if<ProtocolError>(&parsed)) {
    ADD_FAILURE() << line << ": " << error->message;
    return {};
  }
  return std::get<Request>(parsed);
}

std::string ErrorOf(std::string_view line) {
  auto parsed = ParseRequest(line);
  if (auto* error = std::get_if<ProtocolError>(&parsed)) return error->message;
  ADD_FAILURE() << "accepted: " << line;
  return {};
}

TEST(Protocol, ParsesEveryCommand) {
  EXPECT_EQ(Parse(R"({"command":"status"})").command, Command::kStatus);
  const Request babble = Parse(R"({"id": 4, "command":"babble","poses":250})");
  EXPECT_EQ(babble.id, 4);
  EXPECT_EQ(babble.command, Command::kBabble);
  EXPECT_EQ(babble.poses, 250);
  EXPECT_FALSE(Parse(R"({"command":"babble"})").poses.has_value());
  const Request pose = Parse(R"({"command":"reach","target":"pose","file":"targets.yaml"})");
  EXPECT_EQ(pose.target, ReachTarget::kPose);
  EXPECT_EQ(pose.file, "targets.yaml");
  EXPECT_EQ(Parse(R"({"command":"reach"})").target, ReachTarget::kBall);
  EXPECT_FALSE(Parse(R"({"command":"record","action":"stop"})").record_start);
  EXPECT_TRUE(Parse(R"({"command":"ball","action":"aside"})").ball_aside);
  EXPECT_FALSE(Parse(R"({"command":"ball","action":"back"})").ball_aside);
  for (const char* name : {"train", "track", "hold", "idle", "reload", "shutdown"}) {
    EXPECT_EQ(ToString(Parse(std::string(R"({"command":")") + name + "\"}").command), name);
  }
}

TEST(Protocol, FormatThenParseIsIdentity) {
  Request r;
  r.id = 9;
  r.command = Command::kReach;
  r.target = ReachTarget::kPose;
  r.file = "a b.yaml";
  const Request back = Parse(FormatRequest(r));
  EXPECT_EQ(back.id, 9);
  EXPECT_EQ(back.command, Command::kReach);
  EXPECT_EQ(back.file, "a b.yaml");
  Request point;
  point.command = Command::kReach;
  point.target = ReachTarget::kPoint;
  point.point = {0.25, -0.125, 0.59};
  const Request point_back = Parse(FormatRequest(point));
  EXPECT_EQ(point_back.target, ReachTarget::kPoint);
  EXPECT_EQ(point_back.point, point.point);
  Request trajectory;
  trajectory.command = Command::kTrajectory;
  trajectory.joint_names = {"r_elbow", "r_wrist_prosup"};
  trajectory.points = {{{0.1, 0.2}, {}, 0.5}, {{0.3, 0.4}, {0.0, 0.0}, 1.25}};
  const Request trajectory_back = Parse(FormatRequest(trajectory));
  EXPECT_EQ(trajectory_back.joint_names, trajectory.joint_names);
  ASSERT_EQ(trajectory_back.points.size(), 2u);
  EXPECT_EQ(trajectory_back.points[1].positions, trajectory.points[1].positions);
  EXPECT_EQ(trajectory_back.points[1].velocities, trajectory.points[1].velocities);
  EXPECT_TRUE(trajectory_back.points[0].velocities.empty());
  EXPECT_EQ(trajectory_back.points[1].time_from_start_s, 1.25);
  EXPECT_EQ(trajectory_back.start_in_s, 0.0);
  trajectory.start_in_s = -0.75;
  EXPECT_EQ(Parse(FormatRequest(trajectory)).start_in_s, -0.75);
  EXPECT_EQ(ErrorOf(R"({"command":"trajectory","joint_names":["a"],)"
                    R"("points":[{"positions":[0],"time_from_start_s":1}],"start_in_s":61})"),
            "'start_in_s' must be a number of seconds, at most 60");
  Request ball;
  ball.command = Command::kBall;
  ball.ball_aside = false;
  EXPECT_FALSE(Parse(FormatRequest(ball)).ball_aside);
  ball.ball_aside = true;
  EXPECT_TRUE(Parse(FormatRequest(ball)).ball_aside);
}

TEST(Protocol, MalformedRequestsSayWhatWasExpected) {
  EXPECT_EQ(ErrorOf("status"), "request is not valid JSON");
  EXPECT_EQ(ErrorOf("[1,2]"), "request must be a JSON object");
  EXPECT_NE(ErrorOf(R"({"id":1})").find("missing string 'command'; expected one of: status, babble"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"command":"jump"})").find("unknown command 'jump'"), std::string::npos);
  EXPECT_EQ(ErrorOf(R"({"command":"babble","poses":0})"), "'poses' must be an integer in [1, 1000000]");
  EXPECT_EQ(ErrorOf(R"({"command":"babble","poses":"ten"})"), "'poses' must be an integer in [1, 1000000]");
  EXPECT_EQ(ErrorOf(R"({"command":"status","poses":3})"), "'status' takes no argument 'poses'");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"pose"})"),
            "reach pose needs 'file' (five target points per eye)");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"moon"})"),
            "'target' must be \"ball\", \"pose\" or \"point\"");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"point"})"),
            "'point' [x, y, z] goes with 'target': \"point\", and only");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","point":[0.2,0,0.6]})"),
            "'point' [x, y, z] goes with 'target': \"point\", and only");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"point","point":[0.2,0]})"),
            "'point' must be [x, y, z] (the root frame, metres)");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"point","point":[0.2,0,"z"]})"),
            "'point' coordinates must be finite numbers within ±10 m");
  EXPECT_EQ(ErrorOf(R"({"command":"reach","target":"point","point":[0.2,0,1e9]})"),
            "'point' coordinates must be finite numbers within ±10 m");
  EXPECT_EQ(ErrorOf(R"({"command":"record"})"), "record needs 'action': \"start\" or \"stop\"");
  EXPECT_EQ(ErrorOf(R"({"command":"trajectory","points":[]})"),
            "trajectory needs 'joint_names': [name, ...]");
  EXPECT_EQ(ErrorOf(R"({"command":"trajectory","joint_names":["a"]})"),
            "trajectory needs 'points': [{positions, time_from_start_s}, ...]");
  EXPECT_NE(ErrorOf(R"({"command":"trajectory","joint_names":["a"],"points":[{"positions":[1]}]})")
                .find("a trajectory point is {\"positions\": [numbers], \"time_from_start_s\""),
            std::string::npos);
  EXPECT_EQ(ErrorOf(R"({"command":"ball","action":"away"})"),
            "ball needs 'action': \"aside\" or \"back\"");
  EXPECT_EQ(ErrorOf(R"({"command":"ball","action":"aside","dir":"x"})"),
            "'ball' takes no argument 'dir'");
  EXPECT_EQ(ErrorOf(R"({"id":"x","command":"status"})"), "'id' must be an integer");
  EXPECT_NE(ErrorOf(std::string(kMaxRequestBytes + 1, ' ')).find("exceeds the limit"), std::string::npos);
}

TEST(Protocol, RecordStartTakesAnOptionalFolder) {
  const Request start = Parse(R"({"command":"record","action":"start","dir":"/tmp/run 1"})");
  EXPECT_TRUE(start.record_start);
  EXPECT_EQ(start.dir, "/tmp/run 1");
  EXPECT_TRUE(Parse(R"({"command":"record","action":"start"})").dir.empty());
  EXPECT_EQ(Parse(FormatRequest(start)).dir, "/tmp/run 1");
  EXPECT_EQ(ErrorOf(R"({"command":"record","action":"stop","dir":"/tmp/x"})"),
            "record stop takes no 'dir'");
  EXPECT_EQ(ErrorOf(R"({"command":"record","action":"start","dir":""})"),
            "'dir' must be a non-empty string");
  EXPECT_EQ(ErrorOf(R"({"command":"record","action":"start","dir":3})"),
            "'dir' must be a non-empty string");
  EXPECT_EQ(ErrorOf(R"({"command":"status","dir":"/tmp"})"), "'status' takes no argument 'dir'");
}

TEST(Protocol, ErrorKeepsTheRequestId) {
  auto parsed = ParseRequest(R"({"id": 77, "command":"nope"})");
  ASSERT_TRUE(std::holds_alternative<ProtocolError>(parsed));
  EXPECT_EQ(std::get<ProtocolError>(parsed).id, 77);
}

}  // namespace
}  // namespace cubreach::daemon
