#include "apps/cubreachd/protocol.h"

#include <array>
#include <cmath>
#include <utility>

#include <fmt/format.h>

namespace cubreach::daemon {

namespace {
constexpr std::array<std::pair<Command, std::string_view>, 12> kCommands{{
    {Command::kStatus, "status"},
    {Command::kBabble, "babble"},
    {Command::kTrain, "train"},
    {Command::kTrack, "track"},
    {Command::kReach, "reach"},
    {Command::kHold, "hold"},
    {Command::kIdle, "idle"},
    {Command::kReload, "reload"},
    {Command::kRecord, "record"},
    {Command::kBall, "ball"},
    {Command::kTrajectory, "trajectory"},
    {Command::kShutdown, "shutdown"},
}};

std::string CommandList() {
  std::string names;
  for (const auto& [c, name] : kCommands) names += (names.empty() ? "" : ", ") + std::string(name);
  return names;
}

using json = nlohmann::json;

// Keys each command accepts besides "id" and "command".
bool KeyAllowed(Command command, const std::string& key) {
  switch (command) {
    case Command::kBabble: return key == "poses";
    case Command::kReach: return key == "target" || key == "file" || key == "point";
    case Command::kRecord: return key == "action" || key == "dir";
    case Command::kBall: return key == "action";
    case Command::kTrajectory:
      return key == "joint_names" || key == "points" || key == "start_in_s";
    default: return false;
  }
}
}  // namespace

std::string_view ToString(Command command) {
  for (const auto& [c, name] : kCommands) {
    if (c == command) return name;
  }
  return "?";
}

std::variant<Request, ProtocolError> ParseRequest(std::string_view line) {
  if (line.size() > kMaxRequestBytes) {
    return ProtocolError{0, fmt::format("request of {} bytes exceeds the limit of {}", line.size(),
                                        kMaxRequestBytes)};
  }
  const json doc = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return ProtocolError{0, "request is not valid JSON"};
  if (!doc.is_object()) return ProtocolError{0, "request must be a JSON object"};

  Request request;
  if (const auto it = doc.find("id"); it != doc.end()) {
    if (!it->is_number_integer()) return ProtocolError{0, "'id' must be an integer"};
    request.id = it->get<std::int64_t>();
  }
  const auto command = doc.find("command");
  if (command == doc.end() || !command->is_string()) {
    return ProtocolError{request.id, "missing string 'command'; expected one of: " + CommandList()};
  }
  const std::string& name = command->get_ref<const std::string&>();
  bool known = false;
  for (const auto& [c, n] : kCommands) {
    if (n == name) {
      request.command = c;
      known = true;
    }
  }
  if (!known) {
    return ProtocolError{request.id,
                         fmt::format("unknown command '{}'; expected one of: {}", name, CommandList())};
  }
  for (const auto& [key, value] : doc.items()) {
    if (key == "id" || key == "command") continue;
    if (!KeyAllowed(request.command, key)) {
      return ProtocolError{request.id, fmt::format("'{}' takes no argument '{}'", name, key)};
    }
  }

  switch (request.command) {
    case Command::kBabble:
      if (const auto it = doc.find("poses"); it != doc.end()) {
        if (!it->is_number_integer() || it->get<std::int64_t>() < 1 || it->get<std::int64_t>() > 1'000'000) {
          return ProtocolError{request.id, "'poses' must be an integer in [1, 1000000]"};
        }
        request.poses = static_cast<int>(it->get<std::int64_t>());
      }
      break;
    case Command::kReach: {
      const auto target = doc.find("target");
      if (target != doc.end()) {
        if (!target->is_string() || (*target != "ball" && *target != "pose" && *target != "point")) {
          return ProtocolError{request.id, "'target' must be \"ball\", \"pose\" or \"point\""};
        }
        request.target = *target == "ball"   ? ReachTarget::kBall
                         : *target == "pose" ? ReachTarget::kPose
                                             : ReachTarget::kPoint;
      }
      const auto point = doc.find("point");
      if ((point != doc.end()) != (request.target == ReachTarget::kPoint)) {
        return ProtocolError{request.id, "'point' [x, y, z] goes with 'target': \"point\", and only"};
      }
      if (point != doc.end()) {
        if (!point->is_array() || point->size() != 3) {
          return ProtocolError{request.id, "'point' must be [x, y, z] (the root frame, metres)"};
        }
        for (std::size_t i = 0; i < 3; ++i) {
          const json& v = (*point)[i];
          if (!v.is_number() || !std::isfinite(v.get<double>()) ||
              std::abs(v.get<double>()) > kMaxReachPointM) {
            return ProtocolError{request.id,
                                 fmt::format("'point' coordinates must be finite numbers within "
                                             "±{} m", kMaxReachPointM)};
          }
          request.point[i] = v.get<double>();
        }
      }
      const auto file = doc.find("file");
      if (file != doc.end()) {
        if (!file->is_string() || file->get_ref<const std::string&>().empty()) {
          return ProtocolError{request.id, "'file' must be a non-empty string"};
        }
        request.file = file->get<std::string>();
      }
      if (request.target == ReachTarget::kPose && request.file.empty()) {
        return ProtocolError{request.id, "reach pose needs 'file' (five target points per eye)"};
      }
      if (request.target == ReachTarget::kBall && !request.file.empty()) {
        return ProtocolError{request.id, "reach ball takes no 'file'"};
      }
      break;
    }
    case Command::kRecord: {
      const auto action = doc.find("action");
      if (action == doc.end() || !action->is_string() || (*action != "start" && *action != "stop")) {
        return ProtocolError{request.id, "record needs 'action': \"start\" or \"stop\""};
      }
      request.record_start = *action == "start";
      if (const auto dir = doc.find("dir"); dir != doc.end()) {
        if (!dir->is_string() || dir->get_ref<const std::string&>().empty()) {
          return ProtocolError{request.id, "'dir' must be a non-empty string"};
        }
        if (!request.record_start) return ProtocolError{request.id, "record stop takes no 'dir'"};
        request.dir = dir->get<std::string>();
      }
      break;
    }
    case Command::kBall: {
      const auto action = doc.find("action");
      if (action == doc.end() || !action->is_string() ||
          (*action != "aside" && *action != "back")) {
        return ProtocolError{request.id, "ball needs 'action': \"aside\" or \"back\""};
      }
      request.ball_aside = *action == "aside";
      break;
    }
    case Command::kTrajectory: {
      const auto names = doc.find("joint_names");
      if (names == doc.end() || !names->is_array()) {
        return ProtocolError{request.id, "trajectory needs 'joint_names': [name, ...]"};
      }
      for (const json& joint : *names) {
        if (!joint.is_string()) return ProtocolError{request.id, "'joint_names' must be strings"};
        request.joint_names.push_back(joint.get<std::string>());
      }
      const auto points = doc.find("points");
      if (points == doc.end() || !points->is_array()) {
        return ProtocolError{request.id,
                             "trajectory needs 'points': [{positions, time_from_start_s}, ...]"};
      }
      const auto numbers = [](const json& array, std::vector<double>* out) {
        if (!array.is_array()) return false;
        for (const json& v : array) {
          if (!v.is_number()) return false;
          out->push_back(v.get<double>());
        }
        return true;
      };
      for (const json& p : *points) {
        TrajectoryPoint point;
        const auto positions = p.is_object() ? p.find("positions") : p.end();
        const auto time = p.is_object() ? p.find("time_from_start_s") : p.end();
        const auto velocities = p.is_object() ? p.find("velocities") : p.end();
        if (!p.is_object() || positions == p.end() || !numbers(*positions, &point.positions) ||
            time == p.end() || !time->is_number() ||
            (velocities != p.end() && !numbers(*velocities, &point.velocities))) {
          return ProtocolError{request.id,
                               "a trajectory point is {\"positions\": [numbers], "
                               "\"time_from_start_s\": number[, \"velocities\": [numbers]]}"};
        }
        point.time_from_start_s = time->get<double>();
        request.points.push_back(std::move(point));
      }
      if (const auto start = doc.find("start_in_s"); start != doc.end()) {
        if (!start->is_number() || !std::isfinite(start->get<double>()) ||
            start->get<double>() > kMaxTrajectoryStartInS) {
          return ProtocolError{request.id,
                               fmt::format("'start_in_s' must be a number of seconds, at most {}",
                                           kMaxTrajectoryStartInS)};
        }
        request.start_in_s = start->get<double>();
      }
      break;
    }
    default: break;
  }
  return request;
}

std::string FormatRequest(const Request& request) {
  json doc = {{"id", request.id}, {"command", std::string(ToString(request.command))}};
  switch (request.command) {
    case Command::kBabble:
      if (request.poses) doc["poses"] = *request.poses;
      break;
    case Command::kReach:
      doc["target"] = request.target == ReachTarget::kBall   ? "ball"
                      : request.target == ReachTarget::kPose ? "pose"
                                                             : "point";
      if (!request.file.empty()) doc["file"] = request.file;
      if (request.target == ReachTarget::kPoint) doc["point"] = request.point;
      break;
    case Command::kRecord:
      doc["action"] = request.record_start ? "start" : "stop";
      if (request.record_start && !request.dir.empty()) doc["dir"] = request.dir;
      break;
    case Command::kBall:
      doc["action"] = request.ball_aside ? "aside" : "back";
      break;
    case Command::kTrajectory: {
      doc["joint_names"] = request.joint_names;
      json points = json::array();
      for (const TrajectoryPoint& p : request.points) {
        json point = {{"positions", p.positions}, {"time_from_start_s", p.time_from_start_s}};
        if (!p.velocities.empty()) point["velocities"] = p.velocities;
        points.push_back(std::move(point));
      }
      doc["points"] = std::move(points);
      if (request.start_in_s != 0.0) doc["start_in_s"] = request.start_in_s;
      break;
    }
    default: break;
  }
  return doc.dump();
}

json OkReply(std::int64_t id, json result) {
  return {{"id", id}, {"ok", true}, {"result", std::move(result)}};
}

json ErrorReply(std::int64_t id, std::string_view message) {
  return {{"id", id}, {"ok", false}, {"error", std::string(message)}};
}

}  // namespace cubreach::daemon
