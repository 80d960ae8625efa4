#pragma once

/// @file
/// Whether a scenario can start: its objects clear of the robot, the table, the floor and each
/// other, and the robot clear of the table. Checked with the robot's and the environment's own
/// collision shapes, so it lives beside them rather than in the scenario's loader.

#include <optional>
#include <string>

#include "sim/scenario.h"

namespace cubreach::sim {

/// A placement problem: the key it concerns ("ball.position", "objects[2].position",
/// "robot.right_arm_deg") and why.
struct PlacementProblem {
  std::string key;
  std::string message;
};
/// Checks that no object overlaps the robot (at its initial pose), the table, the floor or
/// another object, and that the robot does not start inside the table.
std::optional<PlacementProblem> FindPlacementProblem(const Scenario& scenario);

}  // namespace cubreach::sim
