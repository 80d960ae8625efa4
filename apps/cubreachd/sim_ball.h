#pragma once

/// @file
/// `ball aside|back`: the sim backend's ball, moved as an operator's hands move it on the
/// robot — out of the arm's way while it babbles (a hand that meets it is stopped there, and
/// the dataset learns a pose that was not commanded), then back to the scenario's place to be
/// reached. Other backends have no ball of the daemon's to move; `cubreach sim` (the simulator
/// behind vcan) moves its own on SIGUSR1 (aside) and SIGUSR2 (back).

#include <nlohmann/json.hpp>

#include "apps/cubreachd/protocol.h"
#include "hal/robot.h"

namespace cubreach::daemon {

/// The reply to a `ball` request: ok with where the ball went, or an error saying why not
/// (another backend; a place the arm or something else occupies, where the ball stays).
/// Waits for the simulator's next physics steps (a few milliseconds); the socket's thread.
nlohmann::json MoveSimulatorBall(hal::Robot& robot, const Request& request);

}  // namespace cubreach::daemon
