#include "apps/cubreachd/sim_ball.h"

#include <chrono>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "sim/sim_robot.h"

namespace cubreach::daemon {

nlohmann::json MoveSimulatorBall(hal::Robot& robot, const Request& request) {
  auto* sim_robot = dynamic_cast<sim::SimRobot*>(&robot);
  if (sim_robot == nullptr) {
    return ErrorReply(request.id,
                      fmt::format("'ball' moves the sim backend's ball; the {} backend's is the "
                                  "operator's to move (the simulator behind vcan: SIGUSR1 to "
                                  "`cubreach sim` puts it aside, SIGUSR2 back)",
                                  robot.backend()));
  }
  sim::Simulation& simulation = sim_robot->simulation();
  const sim::Scenario& scenario = simulation.scenario();
  if (!scenario.ball.enabled) {
    return ErrorReply(request.id, fmt::format("scenario '{}' has no ball", scenario.name));
  }
  const Eigen::Vector3d to = request.ball_aside ? sim::Simulation::BallAside(scenario)
                                                : sim::Simulation::BallHome(scenario);
  const char* where = request.ball_aside ? "aside" : "back";
  // Taken at the next physics step (1 ms of simulated time; lock-step: the loop's next cycle).
  const sim::Simulation::BallMove move = simulation.MoveBall(to, std::chrono::seconds(1));
  if (move != sim::Simulation::BallMove::kMoved) {
    return ErrorReply(request.id, fmt::format("ball {} to [{:.3f}, {:.3f}, {:.3f}] m {}", where,
                                              to.x(), to.y(), to.z(), ToString(move)));
  }
  spdlog::info("cubreachd: ball {} (the operator's hands): at [{:.3f}, {:.3f}, {:.3f}] m", where,
               to.x(), to.y(), to.z());
  return OkReply(request.id, {{"ball", where}, {"p_world_m", {to.x(), to.y(), to.z()}}});
}

}  // namespace cubreach::daemon
