// `cubreach ctl COMMAND [ARGS]`: the client of cubreachd's control socket.

#include <chrono>
#include <filesystem>
#include <thread>
#include <string>
#include <vector>

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "apps/cubreach/verbs.h"
#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/joint_trajectory.h"
#include "apps/cubreachd/protocol.h"
#include "core/config_checks.h"
#include "core/config_schema.h"

namespace cubreach::cli {

/// `ctl trajectory FILE`: a JointTrajectory as YAML, the socket request's keys, e.g.
///   joint_names: [r_elbow, r_wrist_prosup]
///   points:
///     - {positions: [1.2, 0.1], time_from_start_s: 1.0}
///     - {positions: [1.3, 0.0], velocities: [0, 0], time_from_start_s: 2.5}
struct TrajectoryFile {
  std::vector<std::string> joint_names;
  std::vector<daemon::TrajectoryPoint> points;
};

}  // namespace cubreach::cli

namespace cubreach::config {
inline constexpr MaxSize kTrajectoryJointsAtMost{daemon::kMaxTrajectoryJoints,
                                                 "a trajectory's joints at most"};
template <>
struct Schema<daemon::TrajectoryPoint> {
  static void Describe(Fields<daemon::TrajectoryPoint>* f) {
    using P = daemon::TrajectoryPoint;
    f->Add("positions", &P::positions, "One position per joint [rad]", Required{},
           kTrajectoryJointsAtMost);
    f->Add("velocities", &P::velocities, "None, or one velocity per joint [rad/s]",
           kTrajectoryJointsAtMost);
    f->Add("time_from_start_s", &P::time_from_start_s, "When the point is reached [s]", Required{});
  }
};
template <>
struct Schema<cli::TrajectoryFile> {
  static void Describe(Fields<cli::TrajectoryFile>* f) {
    using T = cli::TrajectoryFile;
    f->Add("joint_names", &T::joint_names, "The joints, all of one group", Required{},
           kTrajectoryJointsAtMost);
    f->Add("points", &T::points, "The points, in time order", Required{},
           MaxSize{daemon::kMaxTrajectoryPoints, "a trajectory's points at most"});
  }
};
}  // namespace cubreach::config

namespace cubreach::cli {

namespace {

struct CtlOptions {
  std::string socket{"/run/cubreach/cubreachd.sock"};
  int timeout_ms{5000};
  bool json{false};
  std::vector<std::string> get;  ///< JSON pointers into the result: print those values alone
};

nlohmann::json Ask(const CtlOptions& options, const daemon::Request& request) {
  const std::string reply_line =
      daemon::SendRequest(options.socket, daemon::FormatRequest(request), options.timeout_ms);
  nlohmann::json reply = nlohmann::json::parse(reply_line, nullptr, false);
  if (reply.is_discarded() || !reply.is_object()) {
    throw ExitError{1, "cubreachd sent a malformed reply: " + reply_line};
  }
  return reply;
}

void Print(const CtlOptions& options, const nlohmann::json& reply) {
  if (!options.get.empty() && reply.value("ok", false)) {
    const nlohmann::json result = reply.value("result", nlohmann::json());
    for (const std::string& path : options.get) {
      nlohmann::json::json_pointer pointer;
      try {
        pointer = nlohmann::json::json_pointer(path);
      } catch (const nlohmann::json::exception& e) {
        throw ExitError{
            2, fmt::format("--get {}: not a JSON pointer (/state, /activity/last_reach): {}", path,
                           e.what())};
      }
      if (!result.contains(pointer)) {
        throw ExitError{1, fmt::format("--get {}: the reply has no such value", path)};
      }
      const nlohmann::json& value = result.at(pointer);
      fmt::print("{}\n", value.is_string() ? value.get<std::string>() : value.dump());
    }
  } else if (options.json) {
    fmt::print("{}\n", reply.dump(2));
  } else if (reply.value("ok", false)) {
    const auto result = reply.find("result");
    if (result != reply.end() && !result->is_null()) fmt::print("{}\n", result->dump(2));
  }
  if (!reply.value("ok", false)) {
    throw ExitError{1, "cubreachd: " + reply.value("error", std::string("request failed"))};
  }
}

void Send(const CtlOptions& options, const daemon::Request& request) {
  Print(options, Ask(options, request));
}

struct WaitOptions {
  std::string state;  ///< wait while the daemon is in this state
  std::string until;  ///< and (when given) until this JSON pointer of the status is not null
  double timeout_s{60.0};
};

// Polls the status over one process's socket connections (a new `cubreach ctl` process a
// poll is dear where processes start slowly, as under user-mode Linux), then prints the last
// status as `status` would.
void Wait(const CtlOptions& options, const WaitOptions& wait) {
  daemon::Request request;
  request.command = daemon::Command::kStatus;
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(wait.timeout_s);
  nlohmann::json::json_pointer until;
  try {
    if (!wait.until.empty()) until = nlohmann::json::json_pointer(wait.until);
  } catch (const nlohmann::json::exception& e) {
    throw ExitError{2, fmt::format("--until {}: not a JSON pointer: {}", wait.until, e.what())};
  }
  for (;;) {
    const nlohmann::json reply = Ask(options, request);
    const nlohmann::json result = reply.value("result", nlohmann::json());
    const bool in_state = result.value("state", std::string()) == wait.state;
    const bool unset = !wait.until.empty() && (!result.contains(until) || result.at(until).is_null());
    if (!in_state || (!wait.until.empty() && !unset)) return Print(options, reply);
    if (std::chrono::steady_clock::now() > deadline) {
      Print(options, reply);
      throw ExitError{1, fmt::format("still {}{} after {} s", wait.state,
                                     wait.until.empty() ? "" : fmt::format(", {} unset", wait.until),
                                     wait.timeout_s)};
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

}  // namespace

void AddCtlVerb(CLI::App* app) {
  auto options = std::make_shared<CtlOptions>();
  CLI::App* ctl = app->add_subcommand("ctl", "Command a running cubreachd over its control socket");
  ctl->add_option("--socket", options->socket, "Control socket of the daemon")->capture_default_str();
  ctl->add_option("--timeout-ms", options->timeout_ms, "How long to wait for the reply")->capture_default_str();
  ctl->add_flag("--json", options->json, "Print the whole reply as JSON");
  ctl->add_option("--get", options->get,
                  "Print only this value of the result, a JSON pointer (e.g. /state, "
                  "/activity/last_reach; strings unquoted; repeat for several, one a line): "
                  "for scripts");
  ctl->require_subcommand(1);

  auto simple = [&](const char* name, const char* help, daemon::Command command) {
    ctl->add_subcommand(name, help)->callback([options, command] {
      daemon::Request request;
      request.command = command;
      Send(*options, request);
    });
  };
  simple("status", "State, loop timing, faults, model and dataset", daemon::Command::kStatus);
  simple("train", "Train the forward model on the dataset (in the background)", daemon::Command::kTrain);
  simple("track", "Track the ball with the head", daemon::Command::kTrack);
  simple("hold", "Hold the arm where it is", daemon::Command::kHold);
  simple("idle", "Idle the arm (also acknowledges a FAULT)", daemon::Command::kIdle);
  simple("reload", "Re-read the config file (tunables swap in between cycles)", daemon::Command::kReload);
  simple("shutdown", "Arm to its safe state, flush, exit", daemon::Command::kShutdown);

  auto wait = std::make_shared<WaitOptions>();
  CLI::App* w = ctl->add_subcommand(
      "wait", "Wait while the daemon is in a state (and until a status value is set), then print "
              "the status: for scripts");
  w->add_option("--while", wait->state, "The state to wait out (BABBLING, TRAINING, REACHING, ...)")
      ->required();
  w->add_option("--until", wait->until,
                "Stop waiting once this JSON pointer of the status is set (e.g. /activity/ball)");
  w->add_option("--timeout", wait->timeout_s, "At most this long [s] (then exit 1)")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  w->callback([options, wait] { Wait(*options, *wait); });

  auto poses = std::make_shared<int>(0);
  CLI::App* babble = ctl->add_subcommand("babble", "Babble the arm through N safe poses");
  babble->add_option("N", *poses, "Number of poses (default: the config's)")->check(CLI::Range(1, 1000000));
  babble->callback([options, poses] {
    daemon::Request request;
    request.command = daemon::Command::kBabble;
    if (*poses > 0) request.poses = *poses;
    Send(*options, request);
  });

  auto target = std::make_shared<std::vector<std::string>>();
  CLI::App* reach = ctl->add_subcommand(
      "reach", "Reach the ball, a target pose or a point: reach [ball | pose FILE | point X Y Z]");
  reach->add_option("TARGET", *target, "ball (default), or: pose FILE, or: point X Y Z (root frame, m)")
      ->expected(0, 4);
  reach->callback([options, target] {
    daemon::Request request;
    request.command = daemon::Command::kReach;
    if (!target->empty() && (*target)[0] == "pose") {
      if (target->size() != 2) throw ExitError{2, "reach pose needs a FILE"};
      request.target = daemon::ReachTarget::kPose;
      // A path as this shell means it; the daemon reads it only if it lies in its
      // activities.targets_dir (a bare name is taken relative to that folder).
      const std::filesystem::path file = (*target)[1];
      request.file =
          file.has_parent_path() ? std::filesystem::absolute(file).string() : file.string();
    } else if (!target->empty() && (*target)[0] == "point") {
      if (target->size() != 4) throw ExitError{2, "reach point needs X Y Z (root frame, m)"};
      request.target = daemon::ReachTarget::kPoint;
      for (std::size_t i = 0; i < 3; ++i) {
        try {
          std::size_t used = 0;
          request.point[i] = std::stod((*target)[i + 1], &used);
          if (used != (*target)[i + 1].size()) throw std::invalid_argument("trailing");
        } catch (const std::exception&) {
          throw ExitError{2, fmt::format("reach point: '{}' is not a number", (*target)[i + 1])};
        }
      }
    } else if (!target->empty() && ((*target)[0] != "ball" || target->size() != 1)) {
      throw ExitError{2, "expected: reach [ball | pose FILE | point X Y Z]"};
    }
    Send(*options, request);
  });

  auto trajectory_file = std::make_shared<std::string>();
  auto start_in_s = std::make_shared<double>(0.0);
  CLI::App* trajectory = ctl->add_subcommand(
      "trajectory",
      "Move one joint group along the timed points of FILE (YAML: joint_names, points of "
      "positions, time_from_start_s and optional velocities), as a JointTrajectory");
  trajectory->add_option("FILE", *trajectory_file, "The trajectory (YAML)")->required();
  trajectory->add_option("--start-in", *start_in_s,
                         "Start this many seconds after the daemon takes it (at most 60)");
  trajectory->callback([options, trajectory_file, start_in_s] {
    TrajectoryFile file;
    try {
      file = config::LoadFile<TrajectoryFile>(*trajectory_file);
    } catch (const config::ConfigError& e) {
      throw ExitError{2, e.what()};
    }
    daemon::Request request;
    request.command = daemon::Command::kTrajectory;
    request.joint_names = std::move(file.joint_names);
    request.points = std::move(file.points);
    request.start_in_s = *start_in_s;
    Send(*options, request);
  });

  auto action = std::make_shared<std::string>();
  auto dir = std::make_shared<std::string>();
  CLI::App* record = ctl->add_subcommand(
      "record", "Start or stop the per-cycle telemetry recorder: record start [DIR] | stop");
  record->add_option("ACTION", *action, "start | stop")->required()->check(CLI::IsMember({"start", "stop"}));
  record->add_option("DIR", *dir,
                     "start: the folder to record into, inside the daemon's recording.dir "
                     "(relative: to it; default: a new one there, named by time)");
  record->callback([options, action, dir] {
    daemon::Request request;
    request.command = daemon::Command::kRecord;
    request.record_start = *action == "start";
    if (!dir->empty()) {
      if (!request.record_start) throw ExitError{2, "record stop takes no DIR"};
      request.dir = *dir;  // relative: to the daemon's recording.dir
    }
    Send(*options, request);
  });

  auto ball_action = std::make_shared<std::string>();
  CLI::App* ball = ctl->add_subcommand(
      "ball", "The sim backend's ball, as an operator moves it: ball aside | back");
  ball->add_option("ACTION", *ball_action,
                   "aside (out of the arm's way, while babbling) | back (to the scenario's place)")
      ->required()
      ->check(CLI::IsMember({"aside", "back"}));
  ball->callback([options, ball_action] {
    daemon::Request request;
    request.command = daemon::Command::kBall;
    request.ball_aside = *ball_action == "aside";
    Send(*options, request);
  });
}

}  // namespace cubreach::cli
