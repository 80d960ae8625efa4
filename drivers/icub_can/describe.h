#pragma once

/// @file
/// Human-readable text for decoded frames (`cubreach can dump`, logs). Not real-time.

#include <string>

#include "drivers/icub_can/codec.h"

namespace cubreach::icub_can {

/// "POSITION board 1: 2048 -63600", "SET_CONTROL_MODE 1.0 position", "malformed: wrong length".
std::string Describe(const Frame& frame);
std::string Describe(const Message& message);

}  // namespace cubreach::icub_can
