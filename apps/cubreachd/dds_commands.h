#pragma once

/// @file
/// Commands from the ROS 2 graph (`dds.accept_commands`, docs/dds.md): `cubreach/reach_goal`
/// (geometry_msgs/PointStamped): reach that point of the root frame. A thread of its own takes
/// the samples and hands each command to the daemon's own control socket, as `cubreach ctl`
/// would: it passes the same protocol checks, the supervisor and the limiters as every other
/// command, and nothing of the loop is touched from here. A malformed goal (not in the root
/// frame, a coordinate not finite) is logged and ignored; the daemon's answer is logged.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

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

  /// {"reach_goal": {"received", "ignored", "accepted", "refused"}}
  nlohmann::json Status() const;

 private:
  void Run();
  void HandleReachGoal(const void* sample);

  std::filesystem::path socket_;
  std::unique_ptr<dds::Endpoint> reach_goal_;
  std::atomic<std::uint64_t> received_{0}, ignored_{0}, accepted_{0}, refused_{0};
  std::int64_t next_id_{1};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace cubreach::daemon
