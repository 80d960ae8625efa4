#include "apps/cubreachd/status_json.h"

#include <cmath>
#include <numbers>
#include <string>

#include <yaml-cpp/yaml.h>

#include "core/config_schema.h"

namespace cubreach::daemon {

namespace {

template <std::size_t N>
std::array<double, N> Degrees(const std::array<double, N>& radians) {
  std::array<double, N> degrees;
  for (std::size_t i = 0; i < N; ++i) degrees[i] = radians[i] * 180.0 / std::numbers::pi;
  return degrees;
}

nlohmann::json ActivityToJson(const DaemonStatus& s) {
  const control::ControllerStatus& c = s.controller;
  nlohmann::json ball = nullptr;
  if (c.ball_known) {
    ball = {{"p_root_m", c.p_RootBall}, {"spread_m", c.ball_spread_m}, {"frames", c.ball_frames}};
  }
  nlohmann::json markers = nlohmann::json::array();
  for (std::size_t m = 0; m < c.p_RootMarkers.size(); ++m) {
    markers.push_back((c.markers_seen >> m) & 1u ? nlohmann::json(c.p_RootMarkers[m])
                                                 : nlohmann::json(nullptr));
  }
  return {{"mode", control::ToString(c.mode)},
          {"phase", control::ToString(c.phase)},
          {"outcome", control::ToString(c.outcome)},
          {"gaze", control::ToString(c.gaze)},
          {"servo",
           {{"status", control::ToString(c.servo)},
            {"error_px", c.servo_error_px},
            {"rms_px", c.servo_rms_px},
            {"steps", c.servo_steps},
            {"elapsed_s", c.servo_elapsed_s}}},
          {"ball", std::move(ball)},
          {"markers_root_m", std::move(markers)},
          {"workspace_guard",
           {{"stops", c.guard_stops},
            {"last", c.guard_stops > 0 ? nlohmann::json(control::Describe(c.guard_clearance))
                                       : nlohmann::json(nullptr)}}},
          {"contacts",
           {{"count", c.contacts},
            {"last", c.contacts > 0 ? nlohmann::json{{"joint", c.last_contact_joint},
                                                     {"error_deg", c.last_contact_error_deg}}
                                    : nlohmann::json(nullptr)}}},
          {"frames", c.frames},
          {"vision_age_s", std::isfinite(s.vision_age_s) ? nlohmann::json(s.vision_age_s)
                                                         : nlohmann::json(nullptr)},
          {"last_reach", ToString(s.last_reach)},
          {"last_reach_cycle", s.last_reach_cycle},
          {"arm_deg", Degrees(c.arm)},
          {"head_deg", Degrees(c.head)}};
}

// A config section as JSON: scalars that read as JSON (numbers, booleans) are that, names
// stay strings.
nlohmann::json YamlToJson(const YAML::Node& node) {
  if (node.IsMap()) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& entry : node) out[entry.first.as<std::string>()] = YamlToJson(entry.second);
    return out;
  }
  if (node.IsSequence()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& element : node) out.push_back(YamlToJson(element));
    return out;
  }
  if (!node.IsScalar()) return nullptr;
  const std::string& text = node.Scalar();
  return nlohmann::json::accept(text) ? nlohmann::json::parse(text) : nlohmann::json(text);
}

nlohmann::json ControllerTunablesToJson(const control::ControllerTunables& t) {
  return {{"servo", YamlToJson(config::Codec<control::ServoConfig>::Dump(t.servo))},
          {"gaze", YamlToJson(config::Codec<control::GazeConfig>::Dump(t.gaze))},
          {"max_fit_rms_px", t.max_fit_rms_px},
          {"max_border_fraction", t.max_border_fraction},
          {"max_marker_border_fraction", t.max_marker_border_fraction},
          {"min_marker_area_px", t.min_marker_area_px},
          {"retarget_m", t.retarget_m},
          {"retarget_min_fill", t.retarget_min_fill},
          {"retarget_hand_clearance_px", t.retarget_hand_clearance_px}};
}

nlohmann::json FaultToJson(const control::FaultRecord& fault) {
  if (!fault.faulted()) return nullptr;
  return {{"cause", control::ToString(fault.cause)},
          {"description", std::string(fault.text())},
          {"cycle", fault.cycle},
          {"time_ns", fault.time_ns},
          {"previous_cycle_ns", fault.previous_cycle_ns}};
}

// `status`'s "phases": each phase's time in the last complete cycle and the longest [µs].
nlohmann::json PhaseTimesToJson(const PhaseTimes& t) {
  if (!t.valid) return nullptr;
  nlohmann::json last = nlohmann::json::object(), max = nlohmann::json::object();
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
    const char* name = ToString(static_cast<CyclePhase>(p));
    last[name] = static_cast<double>(t.last_ns[p]) * 1e-3;
    max[name] = static_cast<double>(t.max_ns[p]) * 1e-3;
  }
  return {{"cycle", t.cycle},
          {"last_us", std::move(last)},
          {"max_us", std::move(max)},
          {"work_us", static_cast<double>(t.work_ns) * 1e-3},
          {"work_max_us", static_cast<double>(t.work_max_ns) * 1e-3}};
}

}  // namespace

nlohmann::json StatusToJson(const DaemonStatus& s) {
  nlohmann::json transitions = nlohmann::json::array();
  for (std::size_t i = 0; i < s.num_recent_transitions; ++i) {
    const Transition& t = s.transitions[i];
    nlohmann::json entry = {{"from", ToString(t.from)},
                            {"to", ToString(t.to)},
                            {"cause", ToString(t.trigger)},
                            {"cycle", t.cycle}};
    if (t.trigger == Trigger::kFault) entry["fault"] = control::ToString(t.fault_cause);
    transitions.push_back(std::move(entry));
  }
  nlohmann::json groups = nlohmann::json::array();
  for (int g = 0; g < s.num_groups; ++g) {
    const GroupStatus& group = s.groups[static_cast<std::size_t>(g)];
    groups.push_back({{"name", std::string(group.name.data())},
                      {"faults", hal::DescribeFaults(group.faults)},
                      {"mode", hal::ToString(group.mode)},
                      {"enabled", group.enabled},
                      {"lifecycle", hal::ToString(group.lifecycle)},
                      {"last_command", hal::ToString(group.last_command)}});
  }
  const control::FaultMonitorConfig& safety = s.tunables.safety;
  const control::SetpointLimiterConfig& limits = s.tunables.limits;
  nlohmann::json tunables = {{"generation", s.tunables_generation},
                             {"since_cycle", s.tunables_cycle},
                             {"safety",
                              {{"max_vision_age_s", safety.max_vision_age_s},
                               {"overrun_streak", safety.overrun_streak},
                               {"model_output_bound", safety.model_output_bound},
                               {"safe_state", control::ToString(safety.safe_state)}}},
                             {"limits",
                              {{"position_margin_deg", limits.position_margin_deg},
                               {"velocity_fraction", limits.velocity_fraction},
                               {"max_velocity_deg_s", limits.max_velocity_deg_s}}},
                             {"controller", ControllerTunablesToJson(s.tunables.controller)}};
  return {{"running", s.running},
          {"stopping", s.stopping},
          {"cycle", s.cycle},
          {"state", ToString(s.state)},
          {"fault", FaultToJson(s.fault)},
          {"last_fault", FaultToJson(s.last_fault)},
          {"safe_state", control::ToString(s.safe_state)},
          {"overrun_run", s.overrun_run},
          {"tunables", std::move(tunables)},
          {"transitions", std::move(transitions)},
          {"num_transitions", s.num_transitions},
          {"groups", std::move(groups)},
          {"phases", PhaseTimesToJson(s.phases)},
          {"trajectory", {{"active", s.trajectory_active}, {"started", s.trajectories_started}}},
          {"activity", s.has_activities ? ActivityToJson(s) : nlohmann::json(nullptr)}};
}

nlohmann::json ReplyToJson(const HandleResult& reply) {
  switch (reply.kind) {
    case HandleResult::Kind::kStatus:
      return OkReply(reply.id, StatusToJson(reply.status));
    case HandleResult::Kind::kDecision: {
      const DaemonStatus& s = reply.status;
      const Decision& d = reply.decision.decision;
      nlohmann::json result = {{"state", ToString(d.state)}, {"cycle", reply.decision.cycle}};
      if (*d.reason != '\0') result["note"] = d.reason;
      // Accepted is not obeyed: say which groups refused the posture (not powered, faulted).
      nlohmann::json refused = nlohmann::json::array();
      for (int g = 0; g < s.num_groups; ++g) {
        const GroupStatus& group = s.groups[static_cast<std::size_t>(g)];
        if (!RefusedPosture(group.last_command)) continue;
        refused.push_back({{"group", std::string(group.name.data())},
                           {"status", hal::ToString(group.last_command)}});
      }
      if (!refused.empty()) result["posture_refused"] = std::move(refused);
      return OkReply(reply.id, std::move(result));
    }
    case HandleResult::Kind::kShutdown:
      return OkReply(reply.id, {{"stopping", true},
                                {"safe_state", control::ToString(reply.status.safe_state)}});
    case HandleResult::Kind::kError:
      break;
  }
  return ErrorReply(reply.id, reply.error);
}

}  // namespace cubreach::daemon
