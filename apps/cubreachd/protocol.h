#pragma once

/// @file
/// The control protocol of cubreachd: one JSON object per line over a local Unix socket.
///
/// Request:  {"id": 7, "command": "reach", "target": "ball"}
/// Reply:    {"id": 7, "ok": true, "result": {...}}   or   {"id": 7, "ok": false, "error": "..."}
///
/// Commands and their arguments (docs/daemon.md has the full table):
///   status | babble [poses: int] | train | track | reach [target: "ball" | "pose", file: str]
///   | hold | idle | reload | record [action: "start" | "stop", dir: str (start)]
///   | ball [action: "aside" | "back"] (the sim backend's ball, as an operator moves it) | shutdown

#include <cstddef>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

namespace cubreach::daemon {

/// Requests longer than this are refused (and the connection closed).
inline constexpr std::size_t kMaxRequestBytes = 64 * 1024;

enum class Command {
  kStatus,
  kBabble,
  kTrain,
  kTrack,
  kReach,
  kHold,
  kIdle,
  kReload,
  kRecord,
  kBall,
  kTrajectory,
  kShutdown
};
std::string_view ToString(Command command);

/// What a reach reaches: the tracked ball, a target pose (a file), or a point in the root frame
/// (`cubreach/reach_goal` over DDS, `ctl reach point X Y Z`), reached as a ball there would be.
enum class ReachTarget { kBall, kPose, kPoint };

/// The largest |coordinate| of a reach point [m]: beyond it, a point is a mistake, not a goal.
inline constexpr double kMaxReachPointM = 10.0;

/// One point of a `trajectory` (trajectory_msgs/JointTrajectoryPoint's positions, velocities
/// and time_from_start).
struct TrajectoryPoint {
  std::vector<double> positions;   ///< [rad], one per joint name
  std::vector<double> velocities;  ///< [rad/s], none or one per joint name
  double time_from_start_s{0.0};
};

struct Request {
  std::int64_t id{0};  ///< echoed in the reply; 0 when the client gave none
  Command command{Command::kStatus};
  std::optional<int> poses;  ///< babble: number of poses (default from config)
  ReachTarget target{ReachTarget::kBall};
  std::string file;     ///< reach pose: file with five target points per eye
  std::array<double, 3> point{};  ///< reach point: the root frame's x, y, z [m]
  bool record_start{true};
  std::string dir;  ///< record start: the folder to record into (default: by time, config's)
  bool ball_aside{true};  ///< ball: aside (out of the arm's way) or back to the scenario's place
  /// trajectory: the joints, and the points to pass (joint_trajectory.h)
  std::vector<std::string> joint_names;
  std::vector<TrajectoryPoint> points;
  /// trajectory: when its time 0 is, from the request's decision [s]: later (> 0, at most
  /// kMaxTrajectoryStartInS) or earlier (< 0: the points that far along, as a JointTrajectory
  /// stamped in the past is sampled).
  double start_in_s{0.0};
};

/// A trajectory starts at most this long after it was sent [s].
inline constexpr double kMaxTrajectoryStartInS = 60.0;

struct ProtocolError {
  std::int64_t id{0};
  std::string message;
};

/// Parses one request line (without its newline). Never throws: anything malformed,
/// oversized, of the wrong type or unknown becomes a ProtocolError saying what was expected.
std::variant<Request, ProtocolError> ParseRequest(std::string_view line);

/// A request as a line (what `cubreach ctl` sends).
std::string FormatRequest(const Request& request);

nlohmann::json OkReply(std::int64_t id, nlohmann::json result);
nlohmann::json ErrorReply(std::int64_t id, std::string_view message);

}  // namespace cubreach::daemon
