#pragma once

/// @file
/// Commands from the ROS 2 graph (`dds.accept_commands`, docs/dds.md): `cubreach/reach_goal`
/// (geometry_msgs/PointStamped): reach that point of the root frame; `cubreach/joint_trajectory`
/// (trajectory_msgs/JointTrajectory): one group's joints along its points (`trajectory`,
/// apps/cubreachd/joint_trajectory.h, checked as joint_trajectory_controller checks a
/// trajectory). A thread of its own takes
/// the samples and hands each command to the daemon's own control socket, as `cubreach ctl`
/// would: it passes the same protocol checks, the supervisor and the limiters as every other
/// command, and nothing of the loop is touched from here. A malformed goal (not in the root
/// frame, a coordinate not finite) is logged and ignored. A trajectory's stamp is its time 0
/// (0: now), handed over as the request's `start_in_s`; the daemon's answer, a refusal of one
/// starting too late or already ended among them, is logged.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/protocol.h"
#include "dds/participant.h"

namespace cubreach::daemon {

/// The frame reach goals must be in (the iCub's root frame, as `cubreach/ball` is published).
inline constexpr char kReachGoalFrame[] = "root";

class DdsCommandSubscriber {
 public:
  /// Subscribes on `participant` (which must outlive this object); commands go to the control
  /// socket at `socket`. Throws dds::DdsError.
  DdsCommandSubscriber(const dds::Participant& participant, std::filesystem::path socket);
  DdsCommandSubscriber(const DdsCommandSubscriber&) = delete;
  DdsCommandSubscriber& operator=(const DdsCommandSubscriber&) = delete;
  ~DdsCommandSubscriber();

  void Start();
  void Stop();

  /// {"reach_goal": {...}, "joint_trajectory": {...}}, each {"topic", "received", "ignored",
  /// "accepted", "refused"}
  nlohmann::json Status() const;

 private:
  struct Counters {
    std::atomic<std::uint64_t> received{0}, ignored{0}, accepted{0}, refused{0};
  };
  void Run();
  void HandleReachGoal(const void* sample);
  void HandleTrajectory(const void* sample);
  // Asks the control socket; counts and logs its answer.
  void Forward(const Request& request, const std::string& what, Counters* counters);
  static nlohmann::json CountersJson(const dds::Endpoint& endpoint, const Counters& c);

  std::filesystem::path socket_;
  std::unique_ptr<dds::Endpoint> reach_goal_, trajectory_;
  Counters reach_goal_counters_, trajectory_counters_;
  std::int64_t next_id_{1};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace cubreach::daemon
