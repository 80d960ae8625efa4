#pragma once

/// @file
/// SIGHUP and `ctl reload`: re-read the daemon's config file and hand its tunables to the
/// running daemon: the `safety:` and `limits:` sections and the controller's gains, α
/// schedule and detection gates to the loop (between two cycles, all at once), the vision
/// settings (colour database, objects' thresholds, fit method, search windows) to the vision
/// thread (before its next frame). A file that does not load keeps the running config and
/// says where it is wrong (file, line, key). Keys that need a restart (everything else:
/// backends, loop, realtime, logging, control socket, model, babbling, the controller's set-up)
/// are reported and not applied.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/daemon_cycle.h"

namespace cubreach::daemon {

/// The tunables of a daemon config.
DaemonTunables TunablesOf(const app::DaemonConfig& config);

/// Whether a dotted config key ("safety.overrun_streak") is applied by a reload: marked
/// config::Tunable in the schema (itself or a section above it).
bool IsTunableKey(std::string_view key);

/// What a reload of a file would do.
struct ReloadPlan {
  /// The running config with the file's tunables: what runs once the plan is applied.
  app::DaemonConfig next;
  /// Tunable keys whose value changes, as "safety.overrun_streak: 5 -> 7".
  std::vector<std::string> changed;
  /// As "loop.period_s changed: needs a restart" (not applied).
  std::vector<std::string> needs_restart;
  /// A vision tunable changes: the vision thread gets a new pipeline.
  bool vision_changed{false};
};

/// Loads `file` (as cubreachd does at start, backend options checked) and compares it with
/// `running`. Throws config::ConfigError for a file that does not load.
ReloadPlan PlanReload(const std::filesystem::path& file, const app::DaemonConfig& running);

/// Reloads for the daemon; one at a time (SIGHUP and the socket may ask together).
class Reloader {
 public:
  /// `cycle` and `activities` (null: none; vision is then not reloaded) must outlive the
  /// reloader.
  Reloader(std::filesystem::path file, app::DaemonConfig running, DaemonCycle* cycle,
           Activities* activities = nullptr)
      : file_(std::move(file)),
        running_(std::move(running)),
        cycle_(cycle),
        activities_(activities) {}

  /// Plans, hands the tunables to the loop and waits up to `apply_timeout` for the loop to
  /// use them. Returns the reply to `ctl reload` (id `id`) and logs the outcome. A bad file
  /// (or limits the joints cannot take, a colour the database lacks) is an error reply naming
  /// file, line and key; the running config stays.
  nlohmann::json Reload(std::int64_t id,
                        std::chrono::milliseconds apply_timeout = std::chrono::milliseconds(2000));

  const std::filesystem::path& file() const { return file_; }

 private:
  std::mutex mutex_;
  std::filesystem::path file_;
  app::DaemonConfig running_;
  DaemonCycle* cycle_;
  Activities* activities_;
};

}  // namespace cubreach::daemon
