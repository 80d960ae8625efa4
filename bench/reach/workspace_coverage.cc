// Which part of the table the demo's workspace tiles make reachable: a grid of ball positions
// over the whole table, each checked by demo::BallReachability (the oracle servo inside a tile's
// box, the ball in view at the tile's head) for every tile of each arm of the config; printed as a
// map (one character per cell: the first tile that reaches it, '.' none) and as the fraction of
// the cells that the base box alone, each arm's tiles and all of them reach.
//
//   reach_workspace_coverage [--config config/demo.yaml] [--step 0.02]
//                            [--tiles "s0,…,s5;s0,…,s5;…"]   (the config's tile_shifts_deg)
//                            [--plan [--plan-tiles 8] [--plan-stride 3]] [--ball X,Y]
//
// --ball X,Y says which tiles reach one ball on the table. --plan proposes tiles: the cells the
// oracle reaches over the arm's whole joint range (less the margins) are covered greedily from the
// base box on: each round, of the tiles centred on the postures that reach (every stride-th of) the
// cells left, the one that reaches the most; the shifts are printed in the config's form.

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "kinematics/icub.h"

#include "apps/common/demo_config.h"
#include "apps/common/reach_session.h"
#include "apps/common/workspace_tiles.h"
#include "sim/scenario.h"

namespace {
using namespace cubreach;

std::vector<Eigen::Vector3d> Cells(const sim::Scenario& scenario, double step) {
  const double z = scenario.table.top_centre[2] + scenario.ball.radius;
  const double x0 = scenario.table.top_centre[0] - 0.5 * scenario.table.top_size[0];
  const double x1 = scenario.table.top_centre[0] + 0.5 * scenario.table.top_size[0];
  std::vector<Eigen::Vector3d> cells;
  for (double x = x1 - 0.5 * step; x > x0; x -= step)
    for (double y = scenario.table.top_centre[1] + 0.5 * scenario.table.top_size[1];
         y > scenario.table.top_centre[1] - 0.5 * scenario.table.top_size[1]; y -= step)
      cells.emplace_back(x, y, z);
  return cells;
}

int Plan(demo::DemoConfig cfg, const sim::Scenario& scenario, double step, int max_tiles,
         int stride) {
  const control::BabblingConfig base = config::LoadSection<control::BabblingConfig>(cfg.babbling);
  const auto joints = kinematics::ArmBoardJoints(
      kinematics::Side::kRight, kinematics::ParseHardwareVersion(scenario.robot.arm_version));
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  const double margin = cfg.controller.arm_limits.position_margin_deg;
  // The whole range: one tile whose box is the joint limits less the margin.
  control::BabblingConfig wide = base;
  for (std::size_t j = 0; j < 6; ++j) {
    wide.box_min_deg[j] = joints[j].min_position * kDeg + margin;
    wide.box_max_deg[j] = joints[j].max_position * kDeg - margin;
  }
  const control::ControllerConfig whole_config = demo::DemoControllerConfig(cfg, scenario, wide);
  demo::ReachableOptions reachable;
  reachable.pinned_deg = cfg.reachable_pinned_deg;
  reachable.servo_start = demo::BabblingBoxCentre(base);
  const demo::BallReachability whole_check(scenario, whole_config, reachable);
  const std::vector<Eigen::Vector3d> cells = Cells(scenario, step);
  std::vector<control::JointVector> postures(cells.size());
  std::vector<bool> todo(cells.size(), false);
  int reachable_cells = 0;
  for (std::size_t c = 0; c < cells.size(); ++c) {
    todo[c] = whole_check.Reachable(cells[c], &postures[c]);
    reachable_cells += todo[c] ? 1 : 0;
  }
  fmt::print("{} of {} cells reachable over the whole joint range\n", reachable_cells,
             cells.size());
  std::vector<std::array<double, 6>> plan_shifts;
  // Greedy: each round, of the tiles centred on the postures of the cells left, the one that
  // reaches the most of them (every `stride`-th cell tried).
  for (int round = 0; round < max_tiles; ++round) {
    std::vector<std::array<double, 6>> candidates;
    if (round == 0) {
      candidates.push_back({0, 0, 0, 0, 0, 0});
    } else {
      int n = 0;
      for (std::size_t c = 0; c < cells.size(); ++c) {
        if (!todo[c] || n++ % stride != 0) continue;
        std::array<double, 6> shift{};
        for (std::size_t j = 0; j < 6; ++j) {
          // Half the box and a degree, so that the rounded shift keeps it inside the limits.
          const double half = 0.5 * (base.box_max_deg[j] - base.box_min_deg[j]) + 1.0;
          const double centre = std::clamp(postures[c](static_cast<int>(j)) * kDeg,
                                           joints[j].min_position * kDeg + half,
                                           joints[j].max_position * kDeg - half);
          shift[j] = std::round(centre - 0.5 * (base.box_max_deg[j] + base.box_min_deg[j]));
        }
        candidates.push_back(shift);
      }
    }
    if (candidates.empty()) break;
    int best_count = 0;
    std::vector<bool> best_cover;
    std::array<double, 6> best{};
    for (const auto& shift : candidates) {
      demo::DemoConfig one = cfg;
      one.tile_shifts_deg = {shift};
      const demo::WorkspaceTile tile = demo::MakeWorkspaceTiles(one, scenario).front();
      demo::ReachableOptions r = reachable;
      r.servo_start = tile.servo_start;
      const demo::BallReachability check(scenario, tile.controller, r);
      std::vector<bool> cover(cells.size(), false);
      int count = 0;
      for (std::size_t c = 0; c < cells.size(); ++c) {
        if (todo[c] && check.Reachable(cells[c])) {
          cover[c] = true;
          ++count;
        }
      }
      if (count > best_count) {
        best_count = count;
        best_cover = cover;
        best = shift;
      }
    }
    if (best_count == 0) break;
    plan_shifts.push_back(best);
    int left = 0;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (best_cover[c]) todo[c] = false;
      left += todo[c] ? 1 : 0;
    }
    fmt::print("tile {}: shift [{}] covers {} new cells; {} left\n", plan_shifts.size() - 1,
               fmt::join(best, ", "), best_count, left);
    std::fflush(stdout);
  }
  cfg.tile_shifts_deg = plan_shifts;
  fmt::print("tile_shifts_deg:\n");
  for (const auto& s : cfg.tile_shifts_deg) fmt::print("  - [{}]\n", fmt::join(s, ", "));
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  std::string config_file, tiles_text, ball_text;
  double step = 0.02;
  bool plan = false;
  int plan_tiles = 8, plan_stride = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--plan") {
      plan = true;
    } else if (has_value && a == "--config") {
      config_file = argv[++i];
    } else if (has_value && a == "--step") {
      step = std::stod(argv[++i]);
    } else if (has_value && a == "--tiles") {
      tiles_text = argv[++i];
    } else if (has_value && a == "--plan-tiles") {
      plan_tiles = std::stoi(argv[++i]);
    } else if (has_value && a == "--plan-stride") {
      plan_stride = std::stoi(argv[++i]);
    } else if (has_value && a == "--ball") {
      ball_text = argv[++i];
    } else {
      fmt::print(stderr, "reach_workspace_coverage: unknown or incomplete option '{}'\n", a);
      return 2;
    }
  }
  demo::DemoConfig cfg;
  if (!config_file.empty()) cfg = config::LoadFile<demo::DemoConfig>(config_file);
  if (!tiles_text.empty()) {
    cfg.tile_shifts_deg.clear();
    std::stringstream tiles_in(tiles_text);
    for (std::string tile; std::getline(tiles_in, tile, ';');) {
      std::array<double, 6> shift{};
      std::stringstream in(tile);
      std::string v;
      for (std::size_t j = 0; j < 6 && std::getline(in, v, ','); ++j) shift[j] = std::stod(v);
      cfg.tile_shifts_deg.push_back(shift);
    }
  }
  const sim::Scenario scenario =
      cfg.scenario.empty() ? sim::Scenario{} : sim::LoadScenario(cfg.scenario);
  if (plan) return Plan(cfg, scenario, step, plan_tiles, plan_stride);
  const std::vector<demo::WorkspaceTile> tiles = demo::MakeWorkspaceTiles(cfg, scenario);
  std::vector<std::unique_ptr<demo::BallReachability>> checks;
  for (const auto& t : tiles) {
    demo::ReachableOptions reachable;
    reachable.pinned_deg = cfg.reachable_pinned_deg;
    reachable.servo_start = t.servo_start;
    checks.push_back(std::make_unique<demo::BallReachability>(scenario, t.controller, reachable));
    fmt::print("tile {}: box [{:.0f}] … [{:.0f}] deg, head [{:.1f}] deg\n", t.name,
               fmt::join(t.controller.arm_box_min_deg, ", "),
               fmt::join(t.controller.arm_box_max_deg, ", "),
               fmt::join(t.controller.fixed_head_deg, ", "));
  }
  const double z = scenario.table.top_centre[2] + scenario.ball.radius;
  if (!ball_text.empty()) {
    // One ball: which tiles reach it.
    const auto comma = ball_text.find(',');
    const Eigen::Vector3d ball(std::stod(ball_text.substr(0, comma)),
                               std::stod(ball_text.substr(comma + 1)), z);
    for (std::size_t t = 0; t < checks.size(); ++t)
      fmt::print("ball ({:.3f}, {:.3f}): {} {}\n", ball.x(), ball.y(), tiles[t].name,
                 checks[t]->Reachable(ball) ? "reaches it" : "does not reach it");
    return 0;
  }
  int cells = 0, base = 0, any = 0, right = 0, left = 0;
  // Rows far (large x) to near, columns left (+y) to right (−y): the robot's view from above.
  std::string row;
  double row_x = std::nan("");
  for (const Eigen::Vector3d& cell : Cells(scenario, step)) {
    if (cell.x() != row_x) {  // a new row
      if (!row.empty()) fmt::print("{}\n", row);
      row_x = cell.x();
      row = fmt::format("x {:5.2f} ", row_x);
    }
    ++cells;
    char c = '.';
    bool by_right = false, by_left = false;
    for (std::size_t t = 0; t < checks.size(); ++t) {
      bool& by_arm = tiles[t].arm == kinematics::Side::kLeft ? by_left : by_right;
      if (by_arm || !checks[t]->Reachable(cell)) continue;
      if (c == '.') c = static_cast<char>(t < 10 ? '0' + t : 'a' + (t - 10));
      if (t == 0) ++base;
      by_arm = true;
    }
    right += by_right ? 1 : 0;
    left += by_left ? 1 : 0;
    any += by_right || by_left ? 1 : 0;
    row += c;
  }
  fmt::print("{}\n", row);
  fmt::print(
      "cells {} (step {:.3f} m): the base box reaches {} ({:.1f} %), the {} tiles {} ({:.1f} %), "
      "{:.1f}x; the right arm's tiles {}, the left arm's {}\n",
      cells, step, base, 100.0 * base / cells, tiles.size(), any, 100.0 * any / cells,
      base > 0 ? static_cast<double>(any) / base : 0.0, right, left);
  return 0;
}
