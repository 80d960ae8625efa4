#pragma once

/// @file
/// The daemon's side of systemd's Type=notify protocol: READY once the loop runs, a STATUS
/// line, and watchdog pings that are only sent while the real-time loop makes progress, so
/// that systemd restarts a daemon whose loop stalled. Without systemd (no NOTIFY_SOCKET)
/// every call does nothing.

#include <chrono>
#include <cstdint>
#include <string>

namespace cubreach::daemon {

class SystemdNotifier {
 public:
  SystemdNotifier();

  bool active() const { return active_; }
  /// The interval at which systemd expects pings (half of WatchdogSec), or zero when the
  /// watchdog is off.
  std::chrono::microseconds watchdog_interval() const { return watchdog_interval_; }

  void Ready(const std::string& status);
  void Status(const std::string& status);
  void Stopping();
  /// Pings the watchdog if `loop_cycles` advanced since the last call; a stalled loop stops
  /// the pings. Returns whether a ping was sent.
  bool PingIfProgressing(std::uint64_t loop_cycles);

 private:
  bool active_{false};
  std::chrono::microseconds watchdog_interval_{0};
  std::uint64_t last_cycles_{0};
  bool first_ping_{true};
};

}  // namespace cubreach::daemon
