#pragma once

/// @file
/// The start-up check of a bus configuration against the capacity of a 1 Mbit/s CAN bus:
/// every frame is counted as a worst-case 8-byte standard frame (135 bit-times with stuffing,
/// Davis et al. 2007), i.e. at most about 7,400 frames/s; a configuration whose traffic would
/// take more than `max_bus_load` of that is refused with the figures.

#include <string>

#include "drivers/icub_can/bus_config.h"

namespace cubreach::icub_can {

inline constexpr double kBitrate = 1e6;  ///< the boards' bus timing is hard-wired to 1 Mbit/s
inline constexpr double kWorstCaseBitsPerFrame = 135;
inline constexpr double kWorstCaseFramesPerSecond = kBitrate / kWorstCaseBitsPerFrame;
/// STATUS is sent on change and forced every 5 s; changes are budgeted at one per second.
inline constexpr double kStatusChangesPerSecond = 1.0;

struct BusLoad {
  int joints{0};
  int boards{0};
  double command_frames_per_s{0};    ///< set-points: joints / command period
  double broadcast_frames_per_s{0};  ///< periodic types × boards / broadcast period
  double status_frames_per_s{0};     ///< forced STATUS plus the change allowance
  double total_frames_per_s{0};
  double capacity_frames_per_s{kWorstCaseFramesPerSecond};
  double share{0};  ///< total / capacity
  /// "right_arm: 7 joints on 4 boards: 1400 command + 800 broadcast + 4.8 status = 2204.8
  /// frames/s, 29.8 % of 7407 worst-case frames/s at 1 Mbit/s"
  std::string Describe() const;
};

BusLoad EstimateBusLoad(const BusConfig& bus);

/// Throws std::invalid_argument with the figures when the load is above bus.max_bus_load.
void CheckBusLoad(const BusConfig& bus);

}  // namespace cubreach::icub_can
