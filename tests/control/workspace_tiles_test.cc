// The demo's workspace tiles (apps/common/workspace_tiles.h): each tile's box is the babbling
// box shifted and its head looks at the hand at the box's centre; the tiles together make more
// of the table reachable than the base box; and on the simulator a ball only a shifted tile
// reaches is given to that tile (its model's rollout), whose rig reaches it.

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gtest/gtest.h>

#include "apps/common/reach_session.h"
#include "apps/common/workspace_tiles.h"
#include "kinematics/camera.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"

namespace cubreach::demo {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The 2 cm cells of the band of the table the right arm reaches (bench/reach/workspace_coverage
// scans the whole table; the arm reaches nothing outside x 0.16 … 0.32, y −0.32 … 0.06).
std::vector<Eigen::Vector3d> TableCells(const sim::Scenario& scenario) {
  std::vector<Eigen::Vector3d> cells;
  const double z = scenario.table.top_centre[2] + scenario.ball.radius;
  for (double x = 0.15; x < 0.34; x += 0.02)
    for (double y = -0.34; y < 0.08; y += 0.02) cells.emplace_back(x, y, z);
  return cells;
}

TEST(WorkspaceTiles, EachIsTheBabblingBoxShiftedWithAHeadLookingAtItsCentre) {
  const DemoConfig config;
  const sim::Scenario scenario;
  const std::vector<WorkspaceTile> tiles = MakeWorkspaceTiles(config, scenario);
  const std::size_t per_arm = config.tile_shifts_deg.size();
  ASSERT_EQ(config.arms.size(), 2u);  // both arms by default
  ASSERT_EQ(tiles.size(), 2 * per_arm);
  ASSERT_GE(per_arm, 2u);
  const control::BabblingConfig base;
  EXPECT_EQ(tiles[0].name, "base");
  EXPECT_EQ(tiles[per_arm].name, "left-base");
  EXPECT_EQ(tiles[per_arm + 1].name, "left-tile-1");
  // The left arm's base tile looks at the table through the scenario's head mirrored.
  const std::array<double, 6> mirrored = kinematics::MirroredHead(scenario.robot.head_deg);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(tiles[0].controller.fixed_head_deg[j], scenario.robot.head_deg[j]);
    EXPECT_EQ(tiles[per_arm].controller.fixed_head_deg[j], mirrored[j]);
  }
  const kinematics::IcubKinematics kin = sim::ScenarioKinematics(scenario.robot);
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    const WorkspaceTile& tile = tiles[t];
    const kinematics::Side arm = t < per_arm ? kinematics::Side::kRight : kinematics::Side::kLeft;
    EXPECT_EQ(tile.arm, arm) << tile.name;
    EXPECT_EQ(tile.controller.arm_side, arm) << tile.name;
    EXPECT_EQ(tile.shift_deg, config.tile_shifts_deg[t % per_arm]) << tile.name;
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_DOUBLE_EQ(tile.babbling.box_min_deg[j], base.box_min_deg[j] + tile.shift_deg[j]);
      EXPECT_DOUBLE_EQ(tile.controller.arm_box_max_deg[j], base.box_max_deg[j] + tile.shift_deg[j]);
      EXPECT_NEAR(tile.servo_start[j],
                  0.5 * (tile.babbling.box_min_deg[j] + tile.babbling.box_max_deg[j]) * kDeg,
                  1e-12);
    }
    // The left hand's markers are the right's with the hand frame's z reversed.
    ASSERT_EQ(tile.controller.hand_markers_m.size(), scenario.robot.markers.size());
    for (std::size_t m = 0; m < scenario.robot.markers.size(); ++m) {
      const auto& p = scenario.robot.markers[m].position;
      const double z = arm == kinematics::Side::kLeft ? -p[2] : p[2];
      EXPECT_EQ(tile.controller.hand_markers_m[m], (std::array<double, 3>{p[0], p[1], z}));
    }
    if (t % per_arm == 0) continue;  // a base tile keeps the scenario's head (mirrored)
    // The markers' centroid at the box centre, through the eyes at the tile's head, lands near
    // both images' centres (the gaze's law leaves the eyes' rest to the head; a few pixels).
    Eigen::Vector3d p_HandCentroid = Eigen::Vector3d::Zero();
    for (const auto& m : tile.controller.hand_markers_m)
      p_HandCentroid += Eigen::Vector3d(m[0], m[1], m[2]) / 5.0;
    const std::array<double, 3> torso{0.0, 0.0, 0.0};
    const Eigen::Vector3d p_Root = kin.X_RootHand(arm, torso, tile.servo_start) * p_HandCentroid;
    std::array<double, 6> head{};
    for (std::size_t j = 0; j < 6; ++j) head[j] = tile.controller.fixed_head_deg[j] * kDeg;
    for (auto eye : {kinematics::Side::kLeft, kinematics::Side::kRight}) {
      Eigen::Vector2d uv;
      ASSERT_TRUE(
          kinematics::Project(k, kin.X_RootCamera(eye, torso, head).inverse() * p_Root, &uv));
      EXPECT_LT((uv - Eigen::Vector2d(k.cx, k.cy)).norm(), 10.0)
          << tile.name << " head "
          << fmt::format("{}", fmt::join(tile.controller.fixed_head_deg, ", "));
    }
  }
}

TEST(WorkspaceTiles, AShiftOutsideTheJointLimitsIsRefusedNamingTheTile) {
  DemoConfig config;
  config.tile_shifts_deg = {{0, 0, 0, 0, 0, 0}, {0, 0, 0, 30, 0, 0}};  // the elbow past 106°
  try {
    MakeWorkspaceTiles(config, sim::Scenario{});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tile_shifts_deg[1]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("joint 3"), std::string::npos) << e.what();
  }
}

TEST(WorkspaceTiles, TogetherTheyReachFourTimesTheTableTheBaseBoxReaches) {
  DemoConfig config;
  config.arms = {kinematics::Side::kRight};  // the band is the right arm's
  const sim::Scenario scenario;
  const std::vector<WorkspaceTile> tiles = MakeWorkspaceTiles(config, scenario);
  std::vector<std::unique_ptr<BallReachability>> checks;
  for (const auto& tile : tiles) {
    ReachableOptions r;
    r.servo_start = tile.servo_start;
    checks.push_back(std::make_unique<BallReachability>(scenario, tile.controller, r));
  }
  int base = 0, any = 0;
  for (const Eigen::Vector3d& cell : TableCells(scenario)) {
    base += checks[0]->Reachable(cell) ? 1 : 0;
    for (const auto& check : checks) {
      if (!check->Reachable(cell)) continue;
      ++any;
      break;
    }
  }
  std::printf("table cells reached: the base box %d, the %zu tiles %d\n", base, tiles.size(), any);
  EXPECT_GE(base, 5);
  EXPECT_GE(any, 4 * base) << "base " << base << " cells, tiles " << any;
}

// The simulator, colours learnt, one rig per tile on one robot, each with the oracle model of
// its own head (to test the tiles' choice and hand-over, not the learning).
class TiledReachSim : public ::testing::Test {
 protected:
  void SetUp() override {
    // Both arms, the left starting as the right's mirror image (as `cubreach demo` has them).
    scenario_.robot.left_arm = true;
    scenario_.robot.left_arm_deg = scenario_.robot.right_arm_deg;
    auto simulation = std::make_shared<sim::Simulation>(scenario_, sim::SimulationOptions{});
    robot_ = sim::MakeSimRobot(simulation);
    HoldArm(*robot_, kinematics::Side::kLeft);
    const std::vector<std::array<double, 7>> postures{
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, 28 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 60 * kDeg, 28 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, -10 * kDeg, -25 * kDeg, 5 * kDeg},
        {-23 * kDeg, 47 * kDeg, 43 * kDeg, 80 * kDeg, -45 * kDeg, -25 * kDeg, 5 * kDeg}};
    colours_ = std::make_unique<ColourLearningResult>(LearnColours(*robot_, postures));
    pipeline_ =
        std::make_unique<vision::Pipeline>(colours_->database, DemoPipelineConfig(scenario_));
    tiles_ = MakeWorkspaceTiles(DemoConfig{}, scenario_);
    for (const auto& tile : tiles_) {
      rigs_.push_back(
          std::make_unique<LockStepRig>(robot_.get(), pipeline_.get(), tile.controller));
      std::array<double, 6> head{};
      for (std::size_t j = 0; j < 6; ++j) head[j] = tile.controller.fixed_head_deg[j] * kDeg;
      oracles_.push_back(std::make_unique<control::OracleModel>(
          robot_->simulation().kinematics(),
          OracleConfig(scenario_, head, tile.controller.fixed_wrist_yaw_deg * kDeg, tile.arm)));
      rigs_.back()->controller().SetModel(oracles_.back().get());
      rig_list_.push_back(rigs_.back().get());
    }
  }

  sim::Scenario scenario_;
  std::unique_ptr<sim::SimRobot> robot_;
  std::unique_ptr<ColourLearningResult> colours_;
  std::unique_ptr<vision::Pipeline> pipeline_;
  std::vector<WorkspaceTile> tiles_;
  std::vector<std::unique_ptr<LockStepRig>> rigs_;
  std::vector<std::unique_ptr<control::OracleModel>> oracles_;
  std::vector<LockStepRig*> rig_list_;
  const std::array<double, 7> home_{-50 * kDeg, 35 * kDeg,  30 * kDeg, 70 * kDeg,
                                    -10 * kDeg, -20 * kDeg, 0.0};
};

TEST_F(TiledReachSim, ABallOnlyAShiftedTileReachesIsGivenToItAndReached) {
  // Of the cells the base box does not reach and a shifted tile does (the kinematic check), the
  // one farthest from the scenario's ball: the base tile's model must not take it either.
  std::vector<std::unique_ptr<BallReachability>> checks;
  for (const auto& tile : tiles_) {
    ReachableOptions r;
    r.servo_start = tile.servo_start;
    checks.push_back(std::make_unique<BallReachability>(scenario_, tile.controller, r));
  }
  const Eigen::Vector3d base_ball(scenario_.ball.position[0], scenario_.ball.position[1],
                                  scenario_.ball.position[2]);
  Eigen::Vector3d ball = Eigen::Vector3d::Constant(std::nan(""));
  double farthest = 0.0;
  for (const Eigen::Vector3d& cell : TableCells(scenario_)) {
    if (checks[0]->Reachable(cell)) continue;
    bool shifted = false;
    for (std::size_t t = 1; t < checks.size() && !shifted; ++t)
      shifted = tiles_[t].arm == kinematics::Side::kRight && checks[t]->Reachable(cell);
    const double d = (cell - base_ball).head<2>().norm();
    if (shifted && d > farthest) {
      farthest = d;
      ball = cell;
    }
  }
  ASSERT_GT(farthest, 0.0) << "no cell only a shifted tile reaches";
  std::printf("the ball at (%.2f, %.2f), %.0f mm from the scenario's\n", ball.x(), ball.y(),
              1000.0 * farthest);
  const std::array<double, 7> home{-50 * kDeg, 35 * kDeg,  30 * kDeg, 70 * kDeg,
                                   -10 * kDeg, -20 * kDeg, 0.0};
  AllArmsHome(rig_list_, tiles_, home, 6.0);
  ASSERT_TRUE(PlaceBall(*rigs_[0], home, 6.0, ball));
  GoHome(*rigs_[0], home, 6.0);
  const BallTrack track = TrackBall(*rigs_[0], 8.0);
  ASSERT_TRUE(track.known);
  const TileChoice choice = ChooseTile(rig_list_, tiles_, track.p_RootBall);
  ASSERT_GE(choice.tile, 1) << "the base tile chosen for a ball its box does not reach: "
                            << choice.refused;
  ASSERT_TRUE(choice.predictions[0].has_value());
  EXPECT_FALSE(choice.predictions[0]->reachable);
  ReachOptions options;
  options.servo_start = tiles_[static_cast<std::size_t>(choice.tile)].servo_start;
  options.attempts = 2;
  const ReachResult r =
      RunReach(*rigs_[static_cast<std::size_t>(choice.tile)], home, options, 1, &track.p_RootBall);
  EXPECT_TRUE(r.success) << tiles_[static_cast<std::size_t>(choice.tile)].name << ": "
                         << control::ToString(r.outcome) << ", palm "
                         << 1000.0 * r.hand_target_distance_m << " mm from its pre-grasp point";
  EXPECT_LT(r.hand_target_distance_m, 0.01);
}

// A ball on the left of the table, the scenario's mirrored: the right arm's base head does not
// see it well enough or its tiles refuse it; the left arm's head finds it, a left tile's model
// takes it, and the left arm reaches it (the palm within 10 mm of its pre-grasp point by truth).
TEST_F(TiledReachSim, ABallOnTheLeftIsFoundAndReachedByTheLeftArm) {
  const Eigen::Vector3d ball(scenario_.ball.position[0], -scenario_.ball.position[1],
                             scenario_.ball.position[2]);
  AllArmsHome(rig_list_, tiles_, home_, 6.0);
  ASSERT_TRUE(PlaceBall(*rigs_[0], home_, 6.0, ball));
  ReachOptions options;
  const auto [looker, track] = TrackFromEachArm(rig_list_, tiles_, home_, options);
  ASSERT_TRUE(track.known);
  const Eigen::Vector3d p_WorldBall =
      robot_->simulation().kinematics().X_WorldRoot() * track.p_RootBall;
  EXPECT_LT((p_WorldBall - ball).norm(), 0.005);
  const TileChoice choice = ChooseTile(rig_list_, tiles_, track.p_RootBall);
  ASSERT_GE(choice.tile, 0) << choice.refused;
  const WorkspaceTile& tile = tiles_[static_cast<std::size_t>(choice.tile)];
  EXPECT_EQ(tile.arm, kinematics::Side::kLeft) << tile.name;
  options.servo_start = tile.servo_start;
  options.attempts = 2;
  const ReachResult r =
      RunReach(*rigs_[static_cast<std::size_t>(choice.tile)], home_, options, 1, &track.p_RootBall);
  EXPECT_TRUE(r.success) << tile.name << ": " << control::ToString(r.outcome) << " "
                         << control::ToString(r.servo) << " " << r.refused << " ranked "
                         << fmt::format("{}", fmt::join(choice.ranked, ",")) << ", palm "
                         << 1000.0 * r.hand_target_distance_m << " mm from its pre-grasp point";
  EXPECT_LT(r.hand_target_distance_m, 0.01);
  // Measured on the left hand: its palm marker, by the simulator's truth, is where RunReach
  // says, and the right hand stayed home, away from the ball.
  const sim::GroundTruth truth = robot_->simulation().Truth();
  EXPECT_LT((truth.left_markers[0].p_World - truth.ball.p_World).norm(), 0.1);
  EXPECT_GT((truth.markers[0].p_World - truth.ball.p_World).norm(), 0.15);
}

}  // namespace
}  // namespace cubreach::demo
