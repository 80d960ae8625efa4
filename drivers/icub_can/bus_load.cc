#include "drivers/icub_can/bus_load.h"

#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::icub_can {

BusLoad EstimateBusLoad(const BusConfig& bus) {
  BusLoad load;
  for (const auto& [name, group] : bus.groups) load.joints += static_cast<int>(group.joints.size());
  const std::vector<int> addresses = UsedAddresses(bus);
  load.boards = static_cast<int>(addresses.size());
  load.command_frames_per_s = load.joints / bus.command_period_s;
  for (int address : addresses) {
    load.broadcast_frames_per_s += bus.broadcast.periodic_types() / BroadcastPeriod(bus, address);
    if (bus.broadcast.status) {
      load.status_frames_per_s += 1000.0 / kBoardStatusPeriodMs + kStatusChangesPerSecond;
    }
  }
  load.total_frames_per_s =
      load.command_frames_per_s + load.broadcast_frames_per_s + load.status_frames_per_s;
  load.share = load.total_frames_per_s / load.capacity_frames_per_s;
  return load;
}

std::string BusLoad::Describe() const {
  return fmt::format(
      "{} joints on {} boards: {:.1f} command + {:.1f} broadcast + {:.1f} status = {:.1f} "
      "frames/s, {:.1f} % of the {:.0f} worst-case 8-byte frames/s a 1 Mbit/s bus carries",
      joints, boards, command_frames_per_s, broadcast_frames_per_s, status_frames_per_s,
      total_frames_per_s, 100.0 * share, capacity_frames_per_s);
}

void CheckBusLoad(const BusConfig& bus) {
  const BusLoad load = EstimateBusLoad(bus);
  if (load.share <= bus.max_bus_load) return;
  // The command rate that would fit, to say what to change.
  const double budget = bus.max_bus_load * load.capacity_frames_per_s -
                        load.broadcast_frames_per_s - load.status_frames_per_s;
  const std::string advice =
      budget > 0 && load.joints > 0
          ? fmt::format("; command_period_s ≥ {:.4f} s would fit", load.joints / budget)
          : "; even without commands the broadcasts exceed it: disable broadcast types";
  throw std::invalid_argument(fmt::format("bus {} over its load budget: {} > {:.0f} % allowed "
                                          "(max_bus_load){}",
                                          bus.interface, load.Describe(), 100.0 * bus.max_bus_load,
                                          advice));
}

}  // namespace cubreach::icub_can
