#pragma once

/// @file
/// The lifecycle of a joint group, after ros2_control's hardware components: communication up
/// and states readable (inactive) is apart from commands accepted (active), and a device that
/// fails puts its group in error, from which it comes back only through inactive and an explicit
/// Activate, never by itself.
///
///     construction/Configure ──► kInactive ──Activate──► kActive
///                                    ▲  ◄──Deactivate──     │
///                                    │                      │ a device silent (or lost)
///                         restored   │                      ▼
///                     (reconfigured) └────────────────── kError
///
/// Commands (Write*, SetControlMode other than kIdle) are taken only while kActive. Activate
/// starts the set-points from the measured positions, so that the first command a group takes
/// after it does not jump.

#include <optional>

#include "hal/types.h"

namespace cubreach::hal {

enum class Lifecycle {
  kInactive,  ///< configured and read, commands refused (kNotEnabled)
  kActive,    ///< commands accepted
  kError,     ///< a device was lost; commands refused (kFault) until it is restored and activated
};
/// "inactive", "active", "error".
const char* ToString(Lifecycle lifecycle);

/// What Activate answers a group in `lifecycle` without doing anything: kOk when it is active
/// already, kFault in error; nothing when it is inactive (the backend activates it).
std::optional<Status> ActivateAnswerOutsideInactive(Lifecycle lifecycle);

}  // namespace cubreach::hal
