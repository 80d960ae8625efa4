#include "apps/cubreachd/systemd_notify.h"

#include <systemd/sd-daemon.h>

#include <cstdlib>

namespace cubreach::daemon {

SystemdNotifier::SystemdNotifier() {
  active_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ = std::chrono::microseconds(usec / 2);
}

void SystemdNotifier::Ready(const std::string& status) {
  if (active_) sd_notifyf(0, "READY=1\nSTATUS=%s", status.c_str());
}

void SystemdNotifier::Status(const std::string& status) {
  if (active_) sd_notifyf(0, "STATUS=%s", status.c_str());
}

void SystemdNotifier::Stopping() {
  if (active_) sd_notify(0, "STOPPING=1");
}

bool SystemdNotifier::PingIfProgressing(std::uint64_t loop_cycles) {
  const bool progressing = first_ping_ || loop_cycles != last_cycles_;
  first_ping_ = false;
  last_cycles_ = loop_cycles;
  if (!progressing || !active_) return false;
  sd_notify(0, "WATCHDOG=1");
  return true;
}

}  // namespace cubreach::daemon
