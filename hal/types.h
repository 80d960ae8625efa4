#pragma once

/// @file
/// Vocabulary shared by every hardware interface: SI units and radians throughout.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace cubreach::hal {

/// Result of a hardware call. Real-time calls return one of these instead of throwing.
enum class Status {
  kOk,
  kUnsupported,      ///< the backend cannot do this (e.g. velocity commands)
  kInvalidArgument,  ///< wrong number of values, NaN, unknown mode
  kNotEnabled,       ///< commands are refused until Enable() (or Activate(), hal/lifecycle.h)
  kFault,            ///< a joint or device is faulted; see the per-joint faults
  kBusy,             ///< the command could not be queued now (e.g. bus not draining)
  kTimeout,          ///< nothing new arrived in time
};
const char* ToString(Status status);

/// How a joint follows its commands.
enum class ControlMode {
  kIdle,      ///< amplifier off or zero output; the joint does not hold position
  kPosition,  ///< moves to a target with the device's own trajectory generator
  kDirect,    ///< tracks a set-point streamed every cycle, without trajectory generation
  kVelocity,  ///< tracks a velocity command
};
const char* ToString(ControlMode mode);

/// Per-joint fault bits; several may be set at once.
enum JointFault : std::uint32_t {
  kNoFault = 0,
  kFaultSilent = 1u << 0,        ///< no state received for longer than allowed
  kFaultDevice = 1u << 1,        ///< the device reports a fault (overcurrent, encoder…)
  kFaultBusOff = 1u << 2,        ///< the communication bus is off
  kFaultLimit = 1u << 3,         ///< the joint is beyond its position limits
  kFaultCommunication = 1u << 4,  ///< commands cannot be delivered
};
using FaultMask = std::uint32_t;
/// Every fault bit, in the order descriptions list them.
inline constexpr JointFault kJointFaults[] = {kFaultSilent, kFaultDevice, kFaultBusOff,
                                              kFaultLimit, kFaultCommunication};
/// One fault bit's name ("silent"), "none" for kNoFault, "?" for anything else.
std::string_view Name(JointFault fault);
/// "silent, bus-off", "none", or with bits no name knows "silent, unknown (0x40)".
std::string DescribeFaults(FaultMask faults);
/// The same into `out` (cut where it is full, always NUL-terminated, `out` not empty), for the
/// real-time thread: no allocation. Returns the text written.
std::string_view DescribeFaults(FaultMask faults, std::span<char> out) noexcept;

/// Limits of one joint.
struct JointLimits {
  double min_position{0.0};  ///< [rad]
  double max_position{0.0};  ///< [rad]
  double max_velocity{0.0};  ///< [rad/s], > 0
};

}  // namespace cubreach::hal
