#include "drivers/icub_can/bus_config.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "core/config_checks.h"
#include "drivers/icub_can/protocol.h"

namespace cubreach::icub_can {

std::uint32_t BroadcastConfig::Mask() const {
  std::uint32_t mask = 0;
  if (position) mask |= BroadcastBit(PeriodicType::kPosition);
  if (pid_val) mask |= BroadcastBit(PeriodicType::kPidVal);
  if (status) mask |= BroadcastBit(PeriodicType::kStatus);
  if (current) mask |= BroadcastBit(PeriodicType::kCurrent);
  if (overflow) mask |= BroadcastBit(PeriodicType::kOverflow);
  if (print) mask |= BroadcastBit(PeriodicType::kPrint);
  if (velocity) mask |= BroadcastBit(PeriodicType::kVelocity);
  if (pid_error) mask |= BroadcastBit(PeriodicType::kPidError);
  if (additional_status) mask |= BroadcastBit(PeriodicType::kAdditionalStatus);
  return mask;
}

int BroadcastConfig::periodic_types() const {
  return (position ? 1 : 0) + (pid_val ? 1 : 0) + (current ? 1 : 0) + (velocity ? 1 : 0) +
         (pid_error ? 1 : 0) + (additional_status ? 1 : 0);
}

std::int32_t RadiansToTicks(double rad, const JointConfig& joint) {
  const double ticks = std::round((rad * kDegPerRad + joint.zero_deg) * joint.encoder);
  constexpr double lo = std::numeric_limits<std::int32_t>::min();
  constexpr double hi = std::numeric_limits<std::int32_t>::max();
  if (!(ticks > lo)) return std::numeric_limits<std::int32_t>::min();  // also NaN
  if (ticks >= hi) return std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(ticks);
}

double TicksToRadians(double ticks, const JointConfig& joint) {
  return (ticks / joint.encoder - joint.zero_deg) * kRadPerDeg;
}

double RadPerSecondToTicksPerSecond(double rad_s, const JointConfig& joint) {
  return rad_s * kDegPerRad * joint.encoder;
}

double TicksPerSecondToRadPerSecond(double ticks_s, const JointConfig& joint) {
  return ticks_s / joint.encoder * kRadPerDeg;
}

std::pair<std::int32_t, std::int32_t> LimitTicks(const JointConfig& joint) {
  const std::int32_t a = RadiansToTicks(joint.min_deg * kRadPerDeg, joint);
  const std::int32_t b = RadiansToTicks(joint.max_deg * kRadPerDeg, joint);
  return {std::min(a, b), std::max(a, b)};
}

double BroadcastPeriod(const BusConfig& bus, int address) {
  for (const BoardConfig& b : bus.boards) {
    if (b.address == address) return (b.type == BoardType::kBll ? kBllSynchroSteps : kMc4SynchroSteps) * 1e-3;
  }
  return kMc4SynchroSteps * 1e-3;
}

std::vector<int> UsedAddresses(const BusConfig& bus) {
  std::set<int> addresses;
  for (const auto& [name, group] : bus.groups) {
    for (const JointConfig& j : group.joints) addresses.insert(j.board);
  }
  return {addresses.begin(), addresses.end()};
}

}  // namespace cubreach::icub_can

namespace cubreach::config {
using namespace icub_can;

namespace {
// A bus addresses boards 1..14, two axes each (the iCub CAN protocol's address range); the
// (board, axis) pairs of a bus are distinct, so it has at most 28 joints, hence groups.
constexpr std::size_t kBoardsPerBus = kMaxBoardAddress - kMinBoardAddress + 1;
constexpr std::size_t kJointsPerBus = 2 * kBoardsPerBus;
constexpr MaxSize kMaxBoards{kBoardsPerBus, "CAN addresses 1..14"};
constexpr MaxSize kMaxJoints{kJointsPerBus, "14 CAN addresses, 2 axes each"};
// One bus per limb on the iCub (5 or 6); twice that leaves room without taking 4096.
constexpr MaxSize kMaxBuses{16, "buses of one robot"};
}  // namespace

void Schema<PidGains>::Describe(Fields<PidGains>* f) {
  f->Add("kp", &PidGains::kp, "Proportional gain (SET_P_GAIN)");
  f->Add("kd", &PidGains::kd, "Derivative gain (SET_D_GAIN)");
  f->Add("ki", &PidGains::ki, "Integral gain (SET_I_GAIN)");
  f->Add("integral_limit", &PidGains::integral_limit, "Integral limit (SET_ILIM_GAIN)");
  f->Add("offset", &PidGains::offset, "Output offset (SET_OFFSET)");
  f->Add("scale", &PidGains::scale, "Output shift (SET_SCALE)", Range{0, 15});
  f->Add("output_limit", &PidGains::output_limit, "Output limit (SET_TLIM)");
  f->Add("stiction_up", &PidGains::stiction_up, "Stiction compensation, positive (SET_POS_STICTION_PARAMS)");
  f->Add("stiction_down", &PidGains::stiction_down, "Stiction compensation, negative");
}

void Schema<JointConfig>::Describe(Fields<JointConfig>* f) {
  f->Add("name", &JointConfig::name, "Joint name", NonEmpty{}, Required{});
  f->Add("board", &JointConfig::board, "CAN address of its board", Range{1, 14}, Required{});
  f->Add("axis", &JointConfig::axis, "Axis on that address", Range{0, 1}, Required{});
  f->Add("encoder", &JointConfig::encoder, "Encoder factor [ticks/deg], signed (Encoder)",
         Required{});
  f->Add("zero_deg", &JointConfig::zero_deg, "Zero offset [deg] (Zeros)");
  f->Add("min_deg", &JointConfig::min_deg, "Lower limit [deg]");
  f->Add("max_deg", &JointConfig::max_deg, "Upper limit [deg]");
  f->Add("max_velocity_deg_s", &JointConfig::max_velocity_deg_s, "Speed limit [deg/s]", Positive{});
  f->Add("reference_speed_deg_s", &JointConfig::reference_speed_deg_s,
         "Default POSITION_MOVE speed [deg/s]", Positive{});
  f->Add("current_limit", &JointConfig::current_limit, "SET_CURRENT_LIMIT [board units]", Positive{});
  f->Add("pid", &JointConfig::pid, "Position PID gains sent at open");
  f->Validate([](const JointConfig& j) -> std::optional<Problem> {
    if (!(std::abs(j.encoder) > 1e-9)) return Problem{"encoder", "expected a non-zero encoder factor"};
    if (!(j.min_deg < j.max_deg)) {
      return Problem{"max_deg", fmt::format("expected max_deg > min_deg ({})", j.min_deg)};
    }
    if (j.reference_speed_deg_s > j.max_velocity_deg_s) {
      return Problem{"reference_speed_deg_s",
                     fmt::format("expected at most max_velocity_deg_s ({})", j.max_velocity_deg_s)};
    }
    const auto [lo, hi] = LimitTicks(j);
    const double span = std::abs((j.max_deg - j.min_deg) * j.encoder);
    if (hi - lo < span - 2 || span > 2e9) {
      return Problem{"encoder", "the limits do not fit in 32-bit encoder ticks"};
    }
    return std::nullopt;
  });
}

void Schema<GroupConfig>::Describe(Fields<GroupConfig>* f) {
  f->Add("joints", &GroupConfig::joints, "The group's joints in order", NonEmpty{}, kMaxJoints,
         Required{});
}

void Schema<BroadcastConfig>::Describe(Fields<BroadcastConfig>* f) {
  f->Add("position", &BroadcastConfig::position, "POSITION (broadcast_pos)");
  f->Add("pid_val", &BroadcastConfig::pid_val, "PID_VAL (broadcast_pid)");
  f->Add("status", &BroadcastConfig::status, "STATUS (broadcast_fault)");
  f->Add("current", &BroadcastConfig::current, "CURRENT (broadcast_current)");
  f->Add("overflow", &BroadcastConfig::overflow, "OVERFLOW (broadcast_overflow)");
  f->Add("print", &BroadcastConfig::print, "PRINT (broadcast_canprint)");
  f->Add("velocity", &BroadcastConfig::velocity, "VELOCITY (broadcast_vel_acc)");
  f->Add("pid_error", &BroadcastConfig::pid_error, "PID_ERROR (broadcast_pid_err)");
  f->Add("additional_status", &BroadcastConfig::additional_status, "ADDITIONAL_STATUS");
  f->Validate([](const BroadcastConfig& b) -> std::optional<Problem> {
    if (!b.position) return Problem{"position", "POSITION broadcasts are how the joints are read; keep them on"};
    if (!b.status) return Problem{"status", "STATUS broadcasts carry faults and modes; keep them on"};
    return std::nullopt;
  });
}

void Schema<BoardConfig>::Describe(Fields<BoardConfig>* f) {
  f->Add("address", &BoardConfig::address, "CAN address", Range{1, 14}, Required{});
  f->Add("type", &BoardConfig::type, "Firmware kind: mc4 (broadcasts every 5 ms) or bll (4 ms)");
}

void Schema<BusConfig>::Describe(Fields<BusConfig>* f) {
  f->Add("interface", &BusConfig::interface, "SocketCAN interface (can0, vcan0, ...)", NonEmpty{});
  f->Add("groups", &BusConfig::groups, "Joint groups on this bus, by name", NonEmpty{}, kMaxJoints,
         Required{});
  f->Add("boards", &BusConfig::boards, "Board types by address (default mc4)", kMaxBoards);
  f->Add("broadcast", &BusConfig::broadcast, "Broadcast policy of every board");
  f->Add("command_period_s", &BusConfig::command_period_s,
         "Set-points go out once per this period [s]", Range{0.0005, 1.0});
  f->Add("silence_periods", &BusConfig::silence_periods,
         "Broadcast periods without POSITION before a board is faulted", Range{1, 1000});
  f->Add("max_bus_load", &BusConfig::max_bus_load,
         "Largest share of the 1 Mbit/s bus the configured traffic may use", Range{0.01, 1.0});
  f->Add("reply_timeout_s", &BusConfig::reply_timeout_s, "Wait for a GET_* reply at open [s]",
         Range{0.001, 10.0});
  f->Add("status_timeout_s", &BusConfig::status_timeout_s,
         "Wait for STATUS to confirm a control mode [s]", Range{0.001, 10.0});
  f->Add("velocity_shift", &BusConfig::velocity_shift, "SET_VEL_SHIFT ([VELOCITY] Shifts)", Range{0, 16});
  f->Add("velocity_timeout_ms", &BusConfig::velocity_timeout_ms,
         "SET_VEL_TIMEOUT ([VELOCITY] Timeout) [ms]", Range{1, 32767});
  f->Add("position_move_every_cycle", &BusConfig::position_move_every_cycle,
         "Send POSITION_MOVE every command period, not only when the target changes");
  f->Add("tx_queue_frames", &BusConfig::tx_queue_frames, "Frames kept while the kernel refuses them",
         Range{1, 65536});
  f->Add("communication_fault_cycles", &BusConfig::communication_fault_cycles,
         "Command periods in a row with undelivered frames before the joints fault", Range{1, 100000});
  f->Add("record", &BusConfig::record, "Record all traffic to this candump log (empty: off)");
  f->Validate([](const BusConfig& bus) -> std::optional<Problem> {
    std::set<std::pair<int, int>> used;
    std::set<std::string> names;
    for (const auto& [group_name, group] : bus.groups) {
      for (std::size_t i = 0; i < group.joints.size(); ++i) {
        const JointConfig& j = group.joints[i];
        if (!used.insert({j.board, j.axis}).second) {
          return Problem{"groups", fmt::format("{}.joints[{}] ({}): board {} axis {} is already "
                                               "used by another joint",
                                               group_name, i, j.name, j.board, j.axis)};
        }
        if (!names.insert(j.name).second) {
          return Problem{"groups", fmt::format("{}.joints[{}]: joint name '{}' appears twice",
                                               group_name, i, j.name)};
        }
      }
    }
    std::set<int> boards;
    for (const BoardConfig& b : bus.boards) {
      if (!boards.insert(b.address).second) {
        return Problem{"boards", fmt::format("address {} listed twice", b.address)};
      }
    }
    return std::nullopt;
  });
}

void Schema<CanBackendOptions>::Describe(Fields<CanBackendOptions>* f) {
  f->Add("buses", &CanBackendOptions::buses, "CAN buses and the joints on each", NonEmpty{},
         kMaxBuses, Required{});
  f->Add("startup_timeout_s", &CanBackendOptions::startup_timeout_s,
         "Before the daemon's first cycle, wait at most this long for every board's broadcast "
         "[s]",
         Range{0.0, 60.0});
  f->Validate([](const CanBackendOptions& o) -> std::optional<Problem> {
    std::set<std::string> groups;
    std::set<std::string> interfaces;
    for (const BusConfig& bus : o.buses) {
      if (!interfaces.insert(bus.interface).second) {
        return Problem{"buses", fmt::format("interface {} appears on two buses", bus.interface)};
      }
      for (const auto& [name, group] : bus.groups) {
        if (!groups.insert(name).second) {
          return Problem{"buses", fmt::format("group {} appears on two buses", name)};
        }
      }
    }
    return std::nullopt;
  });
}

void Schema<ReplayBackendOptions>::Describe(Fields<ReplayBackendOptions>* f) {
  f->Add("log", &ReplayBackendOptions::log, "candump log to play (candump -L format)", NonEmpty{},
         Required{});
  f->Add("rate", &ReplayBackendOptions::rate, "Playback speed (2 = twice as fast)", Positive{});
  f->Add("loop", &ReplayBackendOptions::loop, "Start again at the end");
  f->Add("buses", &ReplayBackendOptions::buses,
         "The buses as recorded (interface names select the log's lines)", NonEmpty{}, kMaxBuses,
         Required{});
}

}  // namespace cubreach::config
