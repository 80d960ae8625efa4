#include "apps/cubreachd/reload.h"

#include <map>
#include <stdexcept>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

namespace cubreach::daemon {

namespace {

using Flat = std::map<std::string, std::string>;

// Every leaf of the effective config (backend options included) by its dotted key.
void Flatten(const YAML::Node& node, const std::string& key, Flat* out) {
  if (node.IsMap()) {
    if (node.size() == 0) (*out)[key] = "{}";
    for (const auto& entry : node) {
      const std::string name = entry.first.as<std::string>();
      Flatten(entry.second, key.empty() ? name : key + "." + name, out);
    }
  } else if (node.IsSequence()) {
    if (node.size() == 0) (*out)[key] = "[]";
    for (std::size_t i = 0; i < node.size(); ++i) {
      Flatten(node[i], fmt::format("{}[{}]", key, i), out);
    }
  } else if (node.IsScalar()) {
    (*out)[key] = node.Scalar();
  } else {
    (*out)[key] = "~";
  }
}

Flat FlatConfig(const app::DaemonConfig& config) {
  Flat flat;
  Flatten(YAML::Load(app::EffectiveConfig(config)), "", &flat);
  return flat;
}

bool IsVisionTunableKey(std::string_view key) {
  return key.starts_with("vision.") && IsTunableKey(key);
}

}  // namespace

DaemonTunables TunablesOf(const app::DaemonConfig& config) {
  return DaemonTunables{config.safety, config.limits,
                        static_cast<const control::ControllerTunables&>(config.controller)};
}

bool IsTunableKey(std::string_view key) {
  return config::IsTunableKey<app::DaemonConfig>(key);
}

ReloadPlan PlanReload(const std::filesystem::path& file, const app::DaemonConfig& running) {
  const app::DaemonConfig loaded = app::LoadDaemonConfig(file);
  ReloadPlan plan;
  plan.next = running;
  config::CopyTunables(loaded, &plan.next);
  const Flat before = FlatConfig(running);
  const Flat after = FlatConfig(loaded);
  Flat keys = before;
  keys.insert(after.begin(), after.end());
  for (const auto& [key, unused] : keys) {
    const auto b = before.find(key);
    const auto a = after.find(key);
    const std::string old_value = b == before.end() ? "(none)" : b->second;
    const std::string new_value = a == after.end() ? "(none)" : a->second;
    if (old_value == new_value) continue;
    if (IsTunableKey(key)) {
      plan.changed.push_back(fmt::format("{}: {} -> {}", key, old_value, new_value));
      plan.vision_changed = plan.vision_changed || IsVisionTunableKey(key);
    } else {
      plan.needs_restart.push_back(fmt::format("{} changed: needs a restart", key));
    }
  }
  return plan;
}

nlohmann::json Reloader::Reload(std::int64_t id, std::chrono::milliseconds apply_timeout) {
  const std::lock_guard lock(mutex_);
  auto refuse = [&](const config::ConfigError& e) {
    spdlog::error("cubreachd: reload refused, the running config is kept: {}", e.what());
    nlohmann::json reply =
        ErrorReply(id, fmt::format("reload refused, the running config is kept: {}", e.what()));
    reply["file"] = e.file();
    reply["line"] = e.line();
    reply["key"] = e.key();
    return reply;
  };
  ReloadPlan plan;
  std::uint64_t generation = 0;
  try {
    plan = PlanReload(file_, running_);
  } catch (const config::ConfigError& e) {
    return refuse(e);
  }
  if (plan.vision_changed && (activities_ == nullptr || !activities_->has_vision())) {
    // No vision thread to take them: they wait for a restart, like any other key.
    std::vector<std::string> applied;
    for (std::string& change : plan.changed) {
      const std::string key = change.substr(0, change.find(':'));
      if (IsVisionTunableKey(key)) {
        plan.needs_restart.push_back(key + " changed: needs a restart (no vision runs)");
      } else {
        applied.push_back(std::move(change));
      }
    }
    plan.changed = std::move(applied);
    plan.next.vision = running_.vision;
    plan.vision_changed = false;
  }
  const DaemonTunables tunables = TunablesOf(plan.next);
  try {
    control::Controller::Validate(tunables.controller);
  } catch (const std::invalid_argument& e) {
    return refuse(app::ConfigErrorAt(file_, "controller", e.what()));
  }
  try {
    cycle_->Validate(tunables);
  } catch (const std::invalid_argument& e) {
    return refuse(app::ConfigErrorAt(file_, "limits.position_margin_deg", e.what()));
  }
  // Vision last of the checks, as it hands its pipeline over when it builds: the loop's part
  // can no longer be refused.
  if (plan.vision_changed) {
    try {
      activities_->RetuneVision(plan.next.vision);
    } catch (const config::ConfigError& e) {
      return refuse(e.file().empty() ? app::ConfigErrorAt(file_, e.key(), e.message()) : e);
    }
  }
  generation = cycle_->Retune(tunables);
  running_ = plan.next;  // handed over: the loop takes it at its next cycle
  for (const std::string& change : plan.changed) spdlog::info("cubreachd: reload: {}", change);
  for (const std::string& key : plan.needs_restart) spdlog::warn("cubreachd: reload: {}", key);

  const auto deadline = std::chrono::steady_clock::now() + apply_timeout;
  DaemonStatus status = cycle_->status();
  while (status.tunables_generation < generation) {
    if (std::chrono::steady_clock::now() >= deadline) {
      spdlog::error("cubreachd: reload: the control loop has not taken the new tunables yet");
      return ErrorReply(id, fmt::format("the control loop has not taken the tunables of {} within "
                                        "{} ms (it will at its next cycle)",
                                        file_.string(), apply_timeout.count()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    status = cycle_->status();
  }
  spdlog::info("cubreachd: reloaded {}: {} tunables changed, in use from cycle {}", file_.string(),
               plan.changed.size(), status.tunables_cycle);
  nlohmann::json result = {{"file", file_.string()},
                           {"generation", generation},
                           {"applied_at_cycle", status.tunables_cycle},
                           {"changed", plan.changed},
                           {"needs_restart", plan.needs_restart}};
  return OkReply(id, std::move(result));
}

}  // namespace cubreach::daemon
