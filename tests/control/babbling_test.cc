// Motor babbling: the Sobol' generator (Joe–Kuo direction numbers), the joint box against the
// limits, the move → settle → capture cycle on the fake arm, the quality gate, skipping poses
// predicted out of view, resuming, the ring towards the writer, and no allocation per cycle.

#include "control/babbling/babbler.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "control/babbling/sobol.h"
#include "hal/fake/fake_robot.h"
#include "kinematics/icub.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::control {
namespace {

using ::testing::HasSubstr;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// ----- Sobol' -------------------------------------------------------------------------------

TEST(SobolTest, FirstPointsMatchJoeKuo) {
  // The first eight points of Joe and Kuo's generator (sobol.cc with new-joe-kuo-6.21201), in
  // its Gray-code order, for dimensions 1–3.
  const double expected[8][3] = {{0.0, 0.0, 0.0},       {0.5, 0.5, 0.5},
                                 {0.75, 0.25, 0.25},    {0.25, 0.75, 0.75},
                                 {0.375, 0.375, 0.625}, {0.875, 0.875, 0.125},
                                 {0.625, 0.125, 0.875}, {0.125, 0.625, 0.375}};
  SobolSequence s(3);
  for (const auto& row : expected) {
    std::array<double, 3> p{};
    ASSERT_TRUE(s.Next(p));
    EXPECT_EQ(p[0], row[0]);
    EXPECT_EQ(p[1], row[1]);
    EXPECT_EQ(p[2], row[2]);
  }
}

TEST(SobolTest, EveryPrefixOfTwoToTheMStratifiesEachDimension) {
  // A (t, s)-sequence in base 2: the first 2^m points put exactly one point in each of the 2^m
  // equal intervals of every coordinate.
  for (int dims : {6, 16}) {
    SobolSequence s(dims);
    std::vector<std::array<double, 16>> points(1024);
    for (auto& p : points) ASSERT_TRUE(s.Next(std::span<double>(p.data(), static_cast<std::size_t>(dims))));
    for (int m : {4, 7, 10}) {
      const int n = 1 << m;
      for (int d = 0; d < dims; ++d) {
        std::set<int> cells;
        for (int i = 0; i < n; ++i) cells.insert(static_cast<int>(points[static_cast<std::size_t>(i)][static_cast<std::size_t>(d)] * n));
        EXPECT_EQ(static_cast<int>(cells.size()), n) << "dimension " << d << ", 2^" << m;
      }
    }
  }
}

TEST(SobolTest, TwoDimensionalProjectionsFillElementaryBoxes) {
  // For dimensions 1 and 2 (t = 0): the first 2^m points put one point in every box of
  // 2^a × 2^(m−a) for a = 0 … m.
  SobolSequence s(2);
  const int m = 8, n = 1 << m;
  std::vector<std::array<double, 2>> p(static_cast<std::size_t>(n));
  for (auto& q : p) s.Next(q);
  for (int a = 0; a <= m; ++a) {
    std::set<std::pair<int, int>> boxes;
    for (const auto& q : p) boxes.insert({static_cast<int>(q[0] * (1 << a)), static_cast<int>(q[1] * (1 << (m - a)))});
    EXPECT_EQ(static_cast<int>(boxes.size()), n) << "a = " << a;
  }
}

TEST(SobolTest, SeekGivesTheSamePointsAsStepping) {
  SobolSequence stepped(6), sought(6);
  std::array<double, 6> a{}, b{};
  for (int i = 0; i < 300; ++i) stepped.Next(a);
  ASSERT_TRUE(sought.Seek(300));
  for (int i = 0; i < 50; ++i) {
    stepped.Next(a);
    sought.Next(b);
    EXPECT_EQ(a, b);
  }
  EXPECT_THROW(SobolSequence(0), std::invalid_argument);
  EXPECT_THROW(SobolSequence(17), std::invalid_argument);
}

// ----- Set-up ---------------------------------------------------------------------------------

std::vector<hal::JointLimits> IcubRightArmLimits() {
  std::vector<hal::JointLimits> limits;
  for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) {
    limits.push_back({j.min_position, j.max_position, 100.0 * kDeg});
  }
  return limits;
}

TEST(BabblerConfigTest, DefaultBoxIsInsideTheIcubLimitsWithTheMargin) {
  const BabblingConfig c;
  const auto limits = IcubRightArmLimits();
  for (int j = 0; j < kNumModelJoints; ++j) {
    EXPECT_GE(c.box_min_deg[static_cast<std::size_t>(j)] * kDeg, limits[static_cast<std::size_t>(j)].min_position + c.limit_margin_deg * kDeg) << j;
    EXPECT_LE(c.box_max_deg[static_cast<std::size_t>(j)] * kDeg, limits[static_cast<std::size_t>(j)].max_position - c.limit_margin_deg * kDeg) << j;
  }
  Babbler b(c, limits);
  for (int j = 0; j < kNumModelJoints; ++j) {
    EXPECT_NEAR(b.box_min()[j], c.box_min_deg[static_cast<std::size_t>(j)] * kDeg, 1e-12);  // not clipped
  }
}

TEST(BabblerConfigTest, BadSettingsAreNamed) {
  const auto limits = IcubRightArmLimits();
  BabblingConfig c;
  c.box_min_deg[3] = 120.0;  // the elbow stops at 106°
  c.box_max_deg[3] = 130.0;
  try {
    Babbler b(c, limits);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("box_min_deg[3]"));
    EXPECT_THAT(e.what(), HasSubstr("outside the joint's limits"));
  }
  c = BabblingConfig{};
  c.wrist_yaw_deg = 24.0;  // limit 25°, margin 5°
  EXPECT_THROW(Babbler(c, limits), std::invalid_argument);
  c = BabblingConfig{};
  c.predicted_in_view = true;  // without a predictor
  EXPECT_THROW(Babbler(c, limits), std::invalid_argument);
  EXPECT_THROW(Babbler(BabblingConfig{}, std::span<const hal::JointLimits>(limits.data(), 6)),
               std::invalid_argument);

  // From YAML: the error names file, line, column and key.
  try {
    config::LoadString<BabblingConfig>("num_poses: 10\nbox_min_deg: [0, 0, 0, 0, 0]\n", "babble.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key(), "box_min_deg");
    EXPECT_THAT(e.what(), HasSubstr("babble.yaml:2:"));
  }
  try {
    config::LoadString<BabblingConfig>("gate:\n  max_fit_rms_px: -1\n", "babble.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "gate.max_fit_rms_px");
    EXPECT_EQ(e.line(), 2);
  }
  const auto loaded = config::LoadString<BabblingConfig>(
      "sampling: uniform\nbox_max_deg: [-20, 60, 60, 100, 20, 5]\n", "babble.yaml");
  EXPECT_EQ(loaded.sampling, BabblingSampling::kUniform);
  EXPECT_EQ(loaded.box_max_deg[3], 100.0);
}

// ----- The cycle on the fake arm ------------------------------------------------------------------

// Detections for a pipeline whose objects 1 … 5 are the markers: each found at a position that
// depends on the joint angles, with quality figures that pass the default gate.
vision::StereoDetections FakeDetections(std::span<const double> q, std::int64_t capture_ns,
                                        std::uint64_t sequence) {
  vision::StereoDetections d;
  d.sequence = sequence;
  for (int e = 0; e < 2; ++e) {
    vision::EyeDetections& eye = d.eyes[static_cast<std::size_t>(e)];
    eye.num_objects = 6;
    eye.capture_ns = capture_ns;
    eye.sequence = sequence;
    for (int o = 1; o <= 5; ++o) {
      vision::Detection& det = eye.objects[static_cast<std::size_t>(o)];
      det.found = true;
      det.status = vision::DetectionStatus::kFound;
      det.u_px = 160.0 + 100.0 * q[0] + 10.0 * o + 5.0 * e;
      det.v_px = 120.0 + 100.0 * q[1] - 3.0 * o;
      det.semi_major_px = 5.0;
      det.semi_minor_px = 4.8;
      det.area_px = 75;
      det.boundary_points = 40;
      det.fit_rms_px = 0.1;
      det.inlier_fraction = 1.0;
    }
  }
  return d;
}

struct FakeRig {
  hal::fake::FakeJointGroup arm{"right_arm", {7, -2.0, 2.0, 3.0, 0.02}};
  hal::JointState state;
  std::vector<double> head = {-0.5, 0.0, -0.3, -0.4, 0.0, 0.2};
  std::int64_t now_ns = 0;
  std::uint64_t sequence = 0;
  vision::StereoDetections detections{};
  std::int64_t frame_period_ns = 33'000'000;
  std::int64_t next_frame_ns = 0;
  FakeRig() {
    state.Resize(7);
    arm.Enable();
    arm.SetControlMode(hal::ControlMode::kPosition);
  }
  // One 1 ms cycle: camera frame when due, babbler, arm.
  BabblerPhase Step(Babbler* b, ArmCommand* cmd) {
    arm.Read(&state);
    if (now_ns >= next_frame_ns) {
      detections = FakeDetections(state.position, now_ns, ++sequence);
      next_frame_ns += frame_period_ns;
    }
    BabblerInput in;
    in.now_ns = now_ns;
    in.arm_position = state.position;
    in.arm_velocity = state.velocity;
    in.head_position = head;
    in.detections = sequence == 0 ? nullptr : &detections;
    const BabblerPhase p = b->Cycle(in, cmd);
    EXPECT_EQ(ApplyArmCommand(*cmd, &arm), hal::Status::kOk);
    arm.Advance(0.001, now_ns);
    now_ns += 1'000'000;
    return p;
  }
};

BabblingConfig SmallConfig() {
  BabblingConfig c;
  c.box_min_deg = {-30, -30, -30, -30, -30, -30};
  c.box_max_deg = {30, 30, 30, 30, 30, 30};
  c.num_poses = 20;
  c.settle_s = 0.05;
  c.reference_speed_deg_s = 120.0;
  return c;
}

std::vector<hal::JointLimits> FakeLimits() {
  return std::vector<hal::JointLimits>(7, hal::JointLimits{-2.0, 2.0, 3.0});
}

// The daemon's `status` and the demo report progress before babbling's first cycle: nothing
// visited is 0 %, not 100 %.
TEST(BabblerTest, ProgressIsZeroBeforeAnyPoseAndOneForAnEmptySession) {
  FakeRig rig;
  auto b = std::make_unique<Babbler>(SmallConfig(), FakeLimits());
  EXPECT_DOUBLE_EQ(b->progress(), 0.0) << "never started";
  b->Start(5);
  EXPECT_DOUBLE_EQ(b->progress(), 0.0) << "started, no pose visited yet";
  b->Start(5, 0);
  EXPECT_TRUE(b->done());
  EXPECT_DOUBLE_EQ(b->progress(), 1.0) << "a session of no poses is complete";
}

TEST(BabblerTest, MovesSettlesAndCapturesEveryPose) {
  FakeRig rig;
  const BabblingConfig c = SmallConfig();
  auto b = std::make_unique<Babbler>(c, FakeLimits());
  b->Start(0);
  ArmCommand cmd;
  std::vector<std::array<double, 7>> targets;
  std::vector<Capture> captures;
  for (int i = 0; i < 200000 && !b->done(); ++i) {
    rig.Step(b.get(), &cmd);
    if (cmd.new_target) targets.push_back(cmd.position);
    Capture cap;
    while (b->TryPopCapture(&cap)) captures.push_back(cap);
  }
  ASSERT_TRUE(b->done());
  ASSERT_EQ(targets.size(), 20u);
  ASSERT_EQ(captures.size(), 20u);
  const BabblerStats s = b->stats();
  EXPECT_EQ(s.captures, 20);
  EXPECT_EQ(s.poses_visited, 20);
  EXPECT_EQ(s.timeouts, 0);
  EXPECT_DOUBLE_EQ(b->progress(), 1.0);
  for (std::size_t i = 0; i < captures.size(); ++i) {
    const Capture& cap = captures[i];
    EXPECT_EQ(cap.pose, static_cast<std::int64_t>(i));
    // The targets are the Sobol' points of the box, the wrist yaw held.
    const JointVector expected = b->PoseAt(cap.pose);
    for (int j = 0; j < kNumModelJoints; ++j) {
      EXPECT_NEAR(targets[i][static_cast<std::size_t>(j)], expected[j], 1e-12);
      // Measured angles, arrived within the tolerance.
      EXPECT_NEAR(cap.q[static_cast<std::size_t>(j)], expected[j], c.arrive_tolerance_deg * kDeg);
    }
    EXPECT_EQ(targets[i][6], 0.0);
    EXPECT_EQ(cap.num_markers, 5);
    EXPECT_EQ(cap.num_seen(), 5);
    // The image positions come from a frame taken after the arm had settled there.
    EXPECT_NEAR(cap.markers[0].u_px[0], 160.0 + 100.0 * cap.q[0] + 10.0, 100.0 * c.settle_speed_deg_s * kDeg * 0.05 + 1e-9);
    EXPECT_EQ(cap.head[0], rig.head[0]);
  }
}

TEST(BabblerTest, AnArmThatNeverKeepsStillIsGivenUpAfterTheMoveTimeout) {
  // The arm arrives, then jitters (a hand pressed against an obstacle): never slower than the
  // settle speed for settle_s. Each pose is given up after move_timeout_s instead of waiting
  // for ever, and babbling goes on.
  BabblingConfig c = SmallConfig();
  c.num_poses = 3;
  auto b = std::make_unique<Babbler>(c, FakeLimits());
  b->Start(0);
  ArmCommand cmd;
  std::array<double, 7> position{};
  std::array<double, 7> velocity{};
  const std::vector<double> head = {-0.5, 0.0, -0.3, -0.4, 0.0, 0.2};
  vision::StereoDetections d = FakeDetections(position, 0, 1);
  std::int64_t now = 0;
  int cycles = 0;
  for (; cycles < 60000 && !b->done(); ++cycles, now += 1'000'000) {
    const bool jitter = b->phase() == BabblerPhase::kSettling && (cycles / 20) % 2 == 0;
    velocity.fill(jitter ? 2.0 * c.settle_speed_deg_s * kDeg : 0.0);
    d = FakeDetections(position, now, static_cast<std::uint64_t>(cycles + 1));
    BabblerInput in;
    in.now_ns = now;
    in.arm_position = position;
    in.arm_velocity = velocity;
    in.head_position = head;
    in.detections = &d;
    b->Cycle(in, &cmd);
    if (cmd.new_target) position = cmd.position;  // there at once
  }
  ASSERT_TRUE(b->done()) << "stuck in " << ToString(b->phase());
  const BabblerStats s = b->stats();
  EXPECT_EQ(s.poses_visited, 3);
  EXPECT_EQ(s.timeouts, 3);
  EXPECT_EQ(s.captures, 0);
  // Each pose took about its move_timeout_s in settling.
  EXPECT_GT(cycles, static_cast<int>(3 * c.move_timeout_s * 1000));
}

// A wall stops joint 0 beyond `wall` (the hand meets the table): the joint stays there while
// its set-point runs on. The babbler sees it fall behind by more than contact_error_deg, sends
// the arm back to where the move began, gives the pose up and goes on; poses clear of the wall
// are captured as before. With the check off, the same poses press on until the move should
// have ended and are captured where the arm stopped.
TEST(BabblerTest, AContactStopsTheMoveBacksTheArmOffAndBabblingGoesOn) {
  for (const double bound_deg : {8.0, 0.0}) {
    SCOPED_TRACE(bound_deg > 0.0 ? "contact check on" : "contact check off");
    BabblingConfig c = SmallConfig();
    c.num_poses = 16;
    c.contact_error_deg = bound_deg;
    auto b = std::make_unique<Babbler>(c, FakeLimits());
    b->Start(0);
    const double wall = 0.1;  // [rad], inside the box: some poses cross it, some do not
    ArmCommand cmd;
    std::array<double, 7> position{}, velocity{}, setpoint{}, target{}, speed{}, move_start{};
    const std::vector<double> head = {-0.5, 0.0, -0.3, -0.4, 0.0, 0.2};
    vision::StereoDetections d;
    std::int64_t now = 0;
    int crossing = 0, backed_off = 0;
    std::int64_t blocked_since = -1, worst_reaction_ns = 0;
    for (int cycle = 0; cycle < 200000 && !b->done(); ++cycle, now += 1'000'000) {
      d = FakeDetections(position, now, static_cast<std::uint64_t>(cycle + 1));
      const BabblerInput in{now, position, velocity, head, &d, setpoint};
      const std::int64_t contacts_before = b->stats().contacts;
      b->Cycle(in, &cmd);
      if (cmd.new_target) {
        if (b->stats().contacts > contacts_before) {
          // The back-off: to where the move began.
          for (std::size_t j = 0; j < 7; ++j) EXPECT_NEAR(cmd.position[j], move_start[j], 1e-12);
          // Stopped at the wall for no longer than its set-point takes to run the bound ahead.
          ASSERT_GE(blocked_since, 0);
          const double reaction_s = static_cast<double>(now - blocked_since) * 1e-9;
          EXPECT_LE(reaction_s, bound_deg * kDeg / speed[0] + 0.002);
          worst_reaction_ns = std::max(worst_reaction_ns, now - blocked_since);
          ++backed_off;
        } else {
          move_start = position;
          blocked_since = -1;
          if ((cmd.position[0] > wall) != (position[0] > wall)) ++crossing;
        }
        target = cmd.position;
        speed = cmd.reference_speed;
      }
      // The set-points ramp at the reference speeds (a limiter); the joints follow at once,
      // except joint 0, which cannot pass the wall from below.
      for (std::size_t j = 0; j < 7; ++j) {
        const double step = speed[j] * 0.001;
        const double before = position[j];
        setpoint[j] += std::clamp(target[j] - setpoint[j], -step, step);
        position[j] = setpoint[j];
        if (j == 0 && move_start[0] <= wall && position[0] > wall) {
          position[0] = wall;
          if (blocked_since < 0) blocked_since = now;
        }
        velocity[j] = (position[j] - before) / 0.001;
      }
      if (position[0] < wall) blocked_since = -1;
    }
    ASSERT_TRUE(b->done()) << "stuck in " << ToString(b->phase());
    const BabblerStats s = b->stats();
    EXPECT_EQ(s.poses_visited, c.num_poses);
    if (bound_deg > 0.0) {
      EXPECT_GT(s.contacts, 0);
      EXPECT_EQ(s.contacts, backed_off);
      EXPECT_EQ(s.last_contact_joint, 0);
      EXPECT_GE(s.last_contact_error_deg, bound_deg);
      EXPECT_LT(s.last_contact_error_deg, bound_deg + 1.0) << "noticed within a cycle or two";
      EXPECT_EQ(s.timeouts, 0);
      EXPECT_EQ(s.captures + s.contacts, c.num_poses) << "every other pose captured";
    } else {
      EXPECT_EQ(s.contacts, 0);
      EXPECT_GT(s.unreached, 0) << "pressed against the wall and captured there";
    }
    std::printf("contact check %s: %d of %d moves crossed the wall, %lld contacts, %lld "
                "unreached, worst reaction %.1f ms\n",
                bound_deg > 0.0 ? "on" : "off", crossing, c.num_poses,
                static_cast<long long>(s.contacts), static_cast<long long>(s.unreached),
                static_cast<double>(worst_reaction_ns) * 1e-6);
  }
}

TEST(BabblerTest, AllJointsArriveTogether) {
  FakeRig rig;
  auto b = std::make_unique<Babbler>(SmallConfig(), FakeLimits());
  b->Start(5);
  ArmCommand cmd;
  rig.arm.Read(&rig.state);
  for (int i = 0; i < 10 && !cmd.new_target; ++i) rig.Step(b.get(), &cmd);
  ASSERT_TRUE(cmd.new_target);
  // Speed ∝ distance: every joint needs the same time.
  double t = -1.0;
  for (int j = 0; j < 7; ++j) {
    const double d = std::fabs(cmd.position[static_cast<std::size_t>(j)] - rig.state.position[static_cast<std::size_t>(j)]);
    const double v_min = SmallConfig().min_reference_speed_deg_s * kDeg;
    if (d < 1e-3 || cmd.reference_speed[static_cast<std::size_t>(j)] <= v_min * (1 + 1e-12)) continue;
    const double tj = d / cmd.reference_speed[static_cast<std::size_t>(j)];
    if (t < 0) t = tj;
    EXPECT_NEAR(tj, t, 1e-9);
  }
  EXPECT_GT(t, 0.0);
}

TEST(BabblerTest, SetPointsNeverCrossTheLimitsLessTheMargin) {
  // A box far wider than the iCub's limits, both samplings, thousands of poses; the arm teleports
  // to each target so that the loop runs fast.
  const auto limits = IcubRightArmLimits();
  for (BabblingSampling sampling : {BabblingSampling::kSobol, BabblingSampling::kUniform}) {
    BabblingConfig c;
    c.box_min_deg = {-400, -400, -400, -400, -400, -400};
    c.box_max_deg = {400, 400, 400, 400, 400, 400};
    c.sampling = sampling;
    c.num_poses = 3000;
    c.settle_s = 0.0;
    auto b = std::make_unique<Babbler>(c, limits);
    b->Start(0);
    std::array<double, 7> q{};
    for (int j = 0; j < 7; ++j) q[static_cast<std::size_t>(j)] = 0.5 * (limits[static_cast<std::size_t>(j)].min_position + limits[static_cast<std::size_t>(j)].max_position);
    const std::array<double, 7> zero{};
    std::vector<double> head(6, 0.0);
    vision::StereoDetections d{};
    ArmCommand cmd;
    int commands = 0;
    double lowest_margin = 1e9;
    std::array<double, 7> lo_seen, hi_seen;
    lo_seen.fill(1e9);
    hi_seen.fill(-1e9);
    for (std::int64_t t = 0; !b->done() && t < 100000; ++t) {
      d = FakeDetections(q, t * 1'000'000, static_cast<std::uint64_t>(t + 1));
      BabblerInput in{t * 1'000'000, q, zero, head, &d, {}};
      b->Cycle(in, &cmd);
      Capture cap;
      while (b->TryPopCapture(&cap)) {
      }
      if (!cmd.new_target) continue;
      ++commands;
      for (int j = 0; j < 7; ++j) {
        const double p = cmd.position[static_cast<std::size_t>(j)];
        const auto& l = limits[static_cast<std::size_t>(j)];
        lowest_margin = std::min({lowest_margin, p - l.min_position, l.max_position - p});
        lo_seen[static_cast<std::size_t>(j)] = std::min(lo_seen[static_cast<std::size_t>(j)], p);
        hi_seen[static_cast<std::size_t>(j)] = std::max(hi_seen[static_cast<std::size_t>(j)], p);
        EXPECT_TRUE(std::isfinite(cmd.reference_speed[static_cast<std::size_t>(j)]) && cmd.reference_speed[static_cast<std::size_t>(j)] > 0.0);
      }
      q = cmd.position;  // teleport
    }
    EXPECT_EQ(commands, 3000);
    EXPECT_GE(lowest_margin, c.limit_margin_deg * kDeg - 1e-12);
    // The samples do reach the clipped box's edges (the clipping is not vacuous).
    for (int j = 0; j < 6; ++j) {
      EXPECT_LT(lo_seen[static_cast<std::size_t>(j)], limits[static_cast<std::size_t>(j)].min_position + 8.0 * kDeg) << j;
      EXPECT_GT(hi_seen[static_cast<std::size_t>(j)], limits[static_cast<std::size_t>(j)].max_position - 8.0 * kDeg) << j;
    }
  }
}

TEST(BabblerTest, WaitsForAFrameTakenAfterSettlingAndForTheHead) {
  FakeRig rig;
  BabblingConfig c = SmallConfig();
  c.num_poses = 3;
  rig.frame_period_ns = 200'000'000;  // a slow camera: captures must wait for the next frame
  auto b = std::make_unique<Babbler>(c, FakeLimits());
  b->Start(0);
  ArmCommand cmd;
  std::int64_t settled_at = -1;
  int head_moved_cycles = 0;
  Capture cap;
  std::vector<Capture> got;
  while (!b->done() && rig.now_ns < 60'000'000'000) {
    const BabblerPhase before = b->phase();
    // Nudge the head during the second pose's capture phase: the capture must wait.
    const bool nudge = before == BabblerPhase::kCapturing && got.size() == 1 && head_moved_cycles < 300;
    rig.head[2] = nudge ? -0.3 + 0.05 : -0.3;
    if (nudge) ++head_moved_cycles;
    const BabblerPhase after = rig.Step(b.get(), &cmd);
    if (before == BabblerPhase::kSettling && after == BabblerPhase::kCapturing) settled_at = rig.now_ns - 1'000'000;
    while (b->TryPopCapture(&cap)) {
      EXPECT_GE(cap.capture_ns, settled_at);
      got.push_back(cap);
    }
  }
  EXPECT_EQ(got.size(), 3u);
  EXPECT_GT(b->stats().head_waits, 0);
  for (const Capture& g : got) EXPECT_NEAR(g.head[2], -0.3, 1e-12);
}

TEST(BabblerTest, AMovingHeadGoesToEachPosesPostureBeforeTheCapture) {
  BabblingConfig c = SmallConfig();
  c.num_poses = 6;
  c.sampling = BabblingSampling::kUniform;
  c.head_range_deg = {5.0, 0.0, 8.0, 4.0, 4.0, 0.0};
  ASSERT_TRUE(c.head_moves());
  auto run = [&](std::int64_t first, int poses, std::vector<std::array<double, 6>>* targets) {
    FakeRig rig;
    const std::vector<double> start = rig.head;
    auto b = std::make_unique<Babbler>(c, FakeLimits());
    b->Start(first, poses);
    ArmCommand cmd;
    std::array<double, 6> head_target{};
    bool have_target = false;
    Capture cap;
    std::vector<Capture> got;
    while (!b->done() && rig.now_ns < 60'000'000'000) {
      rig.Step(b.get(), &cmd);
      if (cmd.new_head_target) {
        EXPECT_TRUE(cmd.new_target);
        head_target = cmd.head_position;
        have_target = true;
        targets->push_back(head_target);
        for (std::size_t i = 0; i < 6; ++i) {
          EXPECT_LE(std::fabs(head_target[i] - start[i]), c.head_range_deg[i] * kDeg + 1e-12);
        }
      }
      // The head follows its target at 20°/s, as a position loop would.
      for (std::size_t i = 0; have_target && i < 6; ++i) {
        const double step = 20.0 * kDeg * 0.001;
        rig.head[i] += std::clamp(head_target[i] - rig.head[i], -step, step);
      }
      while (b->TryPopCapture(&cap)) got.push_back(cap);
    }
    EXPECT_TRUE(b->done());
    EXPECT_EQ(got.size(), static_cast<std::size_t>(poses));
    // Every capture is taken at its pose's head posture, measured.
    for (std::size_t p = 0; p < got.size(); ++p) {
      for (std::size_t i = 0; i < 6; ++i) {
        EXPECT_NEAR(got[p].head[i], (*targets)[p][i], c.head_tolerance_deg * kDeg);
      }
    }
    return got;
  };
  std::vector<std::array<double, 6>> all, resumed;
  run(0, 6, &all);
  ASSERT_EQ(all.size(), 6u);
  EXPECT_NE(all[0], all[1]);  // a new posture per pose
  // A resumed session draws the same head postures for the same poses.
  run(3, 3, &resumed);
  ASSERT_EQ(resumed.size(), 3u);
  for (std::size_t p = 0; p < 3; ++p) EXPECT_EQ(resumed[p], all[p + 3]);
}

// Where a fake gaze would look: a head posture that depends on the arm's target.
class TestHandGaze final : public HandGazeAim {
 public:
  std::array<double, 6> HeadFor(std::span<const double, 7> arm,
                                const std::array<double, 6>& head) const noexcept override {
    std::array<double, 6> h = head;
    h[0] += 0.2 * arm[0];
    h[2] += 0.3 * arm[1];
    return h;
  }
  std::array<double, 6> Clamp(const std::array<double, 6>& head) const noexcept override {
    std::array<double, 6> h = head;
    h[3] = std::min(h[3], kEyesTiltMax);
    return h;
  }
  static constexpr double kEyesTiltMax = -0.39;  // the rig's head starts at −0.4
};

TEST(BabblerTest, AGazeThatFollowsTheHandSendsTheHeadWhereTheHandWillBe) {
  BabblingConfig c = SmallConfig();
  c.num_poses = 5;
  c.gaze_follows_hand = true;
  c.head_range_deg = {0.0, 0.0, 0.0, 3.0, 0.0, 0.0};  // the eyes' tilt spread past the aim's box
  EXPECT_TRUE(c.head_moves());
  EXPECT_THROW(Babbler(c, FakeLimits()), std::invalid_argument);  // no aim given
  const TestHandGaze aim;
  FakeRig rig;
  const std::vector<double> start = rig.head;
  auto b = std::make_unique<Babbler>(c, FakeLimits(), nullptr,
                                     std::array<hal::CameraIntrinsics, 2>{}, &aim);
  b->Start(0);
  ArmCommand cmd;
  std::array<double, 6> head_target{};
  Capture cap;
  std::vector<Capture> got;
  int head_targets = 0;
  while (!b->done() && rig.now_ns < 60'000'000'000) {
    rig.Step(b.get(), &cmd);
    if (cmd.new_head_target) {
      ++head_targets;
      head_target = cmd.head_position;
      EXPECT_NEAR(head_target[0], start[0] + 0.2 * cmd.position[0], 1e-12);
      EXPECT_NEAR(head_target[2], start[2] + 0.3 * cmd.position[1], 1e-12);
      EXPECT_LE(head_target[3], TestHandGaze::kEyesTiltMax);  // clamped into the aim's box
      EXPECT_GE(head_target[3], start[3] - 3.0 * kDeg - 1e-12);
    }
    for (std::size_t i = 0; head_targets > 0 && i < 6; ++i) rig.head[i] = head_target[i];
    while (b->TryPopCapture(&cap)) got.push_back(cap);
  }
  EXPECT_EQ(head_targets, 5);
  ASSERT_EQ(got.size(), 5u);  // none timed out: every target was one the head could reach
  // Each capture at the head that looks at its pose's hand.
  for (const Capture& g : got) {
    EXPECT_NEAR(g.head[0], start[0] + 0.2 * b->PoseAt(g.pose)[0], 1e-9);
  }
}

TEST(BabblerTest, QualityGateDropsDoubtfulMarkers) {
  vision::Detection d;
  d.found = true;
  d.u_px = 10;
  d.v_px = 20;
  d.semi_major_px = 5.0;
  d.semi_minor_px = 4.9;
  d.area_px = 80;
  d.boundary_points = 40;
  d.fit_rms_px = 0.1;
  d.inlier_fraction = 1.0;
  const MarkerQualityGate g;
  EXPECT_TRUE(PassesGate(d, g));
  auto fails = [&](auto change) {
    vision::Detection x = d;
    change(x);
    return !PassesGate(x, g);
  };
  EXPECT_TRUE(fails([](vision::Detection& x) { x.found = false; }));
  EXPECT_TRUE(fails([](vision::Detection& x) { x.area_px = 5; }));
  EXPECT_TRUE(fails([](vision::Detection& x) { x.boundary_points = 6; }));
  EXPECT_TRUE(fails([](vision::Detection& x) { x.fit_rms_px = 0.8; }));
  EXPECT_TRUE(fails([](vision::Detection& x) { x.border_fraction = 0.2; }));  // cut by the border
  EXPECT_TRUE(fails([](vision::Detection& x) { x.inlier_fraction = 0.6; }));  // half hidden
  EXPECT_TRUE(fails([](vision::Detection& x) { x.semi_minor_px = 2.0; }));    // elongated

  // ExtractMarkers maps marker m to object marker_objects[m], per eye.
  std::vector<double> q(7, 0.1);
  vision::StereoDetections sd = FakeDetections(q, 5, 1);
  sd.eyes[1].objects[3].fit_rms_px = 2.0;  // marker 2 (object 3) bad in the right eye
  sd.eyes[0].capture_ns = 7;
  Capture cap;
  const std::vector<int> objects = {1, 2, 3, 4, 5};
  ExtractMarkers(sd, objects, g, &cap);
  EXPECT_EQ(cap.num_markers, 5);
  EXPECT_EQ(cap.capture_ns, 7);
  EXPECT_TRUE(cap.markers[2].seen[0]);
  EXPECT_FALSE(cap.markers[2].seen[1]);
  EXPECT_EQ(cap.markers[4].u_px[1], sd.eyes[1].objects[5].u_px);
  const std::vector<int> beyond = {1, 7};  // object 7 is not in the pipeline (6 objects)
  ExtractMarkers(sd, beyond, g, &cap);
  EXPECT_EQ(cap.num_markers, 2);
  EXPECT_FALSE(cap.markers[1].seen[0] || cap.markers[1].seen[1]);
}

// A predictor that puts every marker at u = 1000·q0: in view only for q0 < 0.3 rad.
class LinePredictor final : public FeatureModel {
 public:
  std::string_view name() const override { return "line"; }
  void Predict(const JointVector& q, FeatureVector* s, FeatureJacobian* J) override {
    ++calls;
    for (int i = 0; i < kNumFeatures; ++i) (*s)[i] = (i % 2 == 0) ? 1000.0 * q[0] : 100.0;
    if (J != nullptr) J->setZero();
  }
  int calls = 0;
};

TEST(BabblerTest, SkipsPosesPredictedOutOfView) {
  FakeRig rig;
  BabblingConfig c = SmallConfig();
  c.box_min_deg[0] = 0.0;
  c.box_max_deg[0] = 34.4;  // q0 in [0, 0.6] rad: about half the poses out of view
  c.num_poses = 64;
  c.predicted_in_view = true;
  c.view_margin_px = 0.0;
  LinePredictor predictor;
  hal::CameraIntrinsics k;  // 320 × 240
  auto b = std::make_unique<Babbler>(c, FakeLimits(), &predictor,
                                     std::array<hal::CameraIntrinsics, 2>{k, k});
  b->Start(0);
  ArmCommand cmd;
  int moves = 0;
  Capture cap;
  int captured = 0;
  while (!b->done() && rig.now_ns < 600'000'000'000) {
    rig.Step(b.get(), &cmd);
    if (cmd.new_target) {
      ++moves;
      EXPECT_LE(1000.0 * cmd.position[0], 319.0);  // never moves to a pose out of view
    }
    while (b->TryPopCapture(&cap)) ++captured;
  }
  const BabblerStats s = b->stats();
  EXPECT_EQ(moves + s.skipped_out_of_view, 64);
  EXPECT_GT(s.skipped_out_of_view, 20);
  EXPECT_GT(moves, 20);
  EXPECT_EQ(captured, moves);
  EXPECT_GE(predictor.calls, 64);
}

TEST(BabblerTest, ResumesAtAnIndexAndHoldsPosesWhileTheRingIsFull) {
  FakeRig rig;
  BabblingConfig c = SmallConfig();
  c.num_poses = static_cast<int>(Babbler::kRingCapacity) + 20;  // more than the ring holds
  c.settle_s = 0.0;
  c.reference_speed_deg_s = 400.0;
  rig.frame_period_ns = 1'000'000;
  auto b = std::make_unique<Babbler>(c, FakeLimits());
  b->Start(1000);
  ArmCommand cmd;
  // Nobody drains the ring: the babbler must stop and wait rather than lose captures.
  for (int i = 0; i < 2'000'000 && b->stats().ring_full == 0; ++i) rig.Step(b.get(), &cmd);
  ASSERT_GT(b->stats().ring_full, 0);
  EXPECT_FALSE(b->done());
  const std::int64_t held = b->stats().captures;
  EXPECT_EQ(held, static_cast<std::int64_t>(Babbler::kRingCapacity) - 1);
  for (int i = 0; i < 100; ++i) rig.Step(b.get(), &cmd);
  EXPECT_EQ(b->stats().captures, held);  // still holding the pose
  // Drain and finish: every pose arrives once, in order, numbered from the start index.
  std::vector<std::int64_t> poses;
  Capture cap;
  for (int i = 0; i < 2'000'000 && !b->done(); ++i) {
    rig.Step(b.get(), &cmd);
    while (b->TryPopCapture(&cap)) poses.push_back(cap.pose);
  }
  while (b->TryPopCapture(&cap)) poses.push_back(cap.pose);
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(c.num_poses));
  for (std::size_t i = 0; i < poses.size(); ++i) EXPECT_EQ(poses[i], 1000 + static_cast<std::int64_t>(i));
}

TEST(BabblerTest, CycleAllocatesNothing) {
  FakeRig rig;
  BabblingConfig c = SmallConfig();
  c.num_poses = 30;
  c.predicted_in_view = true;
  c.min_markers_in_view = 1;
  LinePredictor predictor;
  auto b = std::make_unique<Babbler>(c, FakeLimits(), &predictor);
  b->Start(0);
  ArmCommand cmd;
  rig.arm.Read(&rig.state);
  vision::StereoDetections d = FakeDetections(rig.state.position, 0, 1);
  std::vector<double> head(6, 0.0);
  std::int64_t now = 0;
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  for (int i = 0; i < 20000 && !b->done(); ++i) {
    rig.arm.Read(&rig.state);
    d.eyes[0].capture_ns = d.eyes[1].capture_ns = now;
    BabblerInput in{now, rig.state.position, rig.state.velocity, head, &d, {}};
    b->Cycle(in, &cmd);
    ApplyArmCommand(cmd, &rig.arm);
    rig.arm.Advance(0.001, now);
    now += 1'000'000;
    Capture cap;
    while (b->TryPopCapture(&cap)) {
    }
  }
  test_support::CountAllocations(false);
  EXPECT_GT(b->stats().captures, 5);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
}

}  // namespace
}  // namespace cubreach::control
