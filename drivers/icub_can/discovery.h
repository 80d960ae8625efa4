#pragma once

/// @file
/// Board discovery with the bootloader broadcast (class 7, data[0] = 0xFF to address 0xF), as
/// canLoader does. Note that on MC4 firmware the broadcast also switches the amplifiers off and
/// clears every broadcast mask: discovering stops a running robot.

#include <vector>

#include "drivers/icub_can/codec.h"
#include "drivers/socketcan/bus.h"

namespace cubreach::icub_can {

/// Sends the broadcast on `bus` and collects the answers for `timeout_s`, sorted by address.
/// Blocks; not for the control thread.
std::vector<BootloaderReply> Discover(socketcan::Bus* bus, double timeout_s);

}  // namespace cubreach::icub_can
