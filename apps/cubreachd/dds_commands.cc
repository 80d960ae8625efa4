#include "apps/cubreachd/dds_commands.h"

#include <pthread.h>

#include <chrono>
#include <cmath>
#include <cstring>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cubreachd/control_socket.h"
#include "apps/cubreachd/protocol.h"
#include "core/config_schema.h"
#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "rt/clock.h"

namespace cubreach::daemon {

DdsCommandSubscriber::DdsCommandSubscriber(const dds::Participant& participant,
                                           std::filesystem::path socket)
    : socket_(std::move(socket)),
      reach_goal_(std::make_unique<dds::Endpoint>(
          participant, dds::Endpoint::Kind::kReader, "cubreach/reach_goal",
          &geometry_msgs_msg_dds__PointStamped__desc, ros2::TypeOf<ros2::PointStamped>().type_hash,
          dds::kDefaultQos)),
      trajectory_(std::make_unique<dds::Endpoint>(
          participant, dds::Endpoint::Kind::kReader, "cubreach/joint_trajectory",
          &trajectory_msgs_msg_dds__JointTrajectory__desc,
          ros2::TypeOf<ros2::JointTrajectory>().type_hash, dds::kDefaultQos)) {}

DdsCommandSubscriber::~DdsCommandSubscriber() {
  Stop();
}

void DdsCommandSubscriber::Start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { Run(); });
}

void DdsCommandSubscriber::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void DdsCommandSubscriber::Run() {
  pthread_setname_np(pthread_self(), "cubreachd-ddscmd");
  void* samples[1] = {nullptr};
  dds_sample_info_t info[1];
  while (!stop_.load()) {
    bool took = false;
    for (const auto& [endpoint, handle] :
         {std::pair{reach_goal_.get(), &DdsCommandSubscriber::HandleReachGoal},
          std::pair{trajectory_.get(), &DdsCommandSubscriber::HandleTrajectory}}) {
      const dds_return_t n = dds_take(endpoint->handle(), samples, info, 1, 1);
      if (n <= 0) continue;
      took = true;
      if (info[0].valid_data) (this->*handle)(samples[0]);
      dds_return_loan(endpoint->handle(), samples, n);
    }
    if (!took) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void DdsCommandSubscriber::HandleReachGoal(const void* sample) {
  const auto& goal = *static_cast<const geometry_msgs_msg_dds__PointStamped_*>(sample);
  reach_goal_counters_.received.fetch_add(1, std::memory_order_relaxed);
  const char* frame = goal.header.frame_id != nullptr ? goal.header.frame_id : "";
  const double p[3] = {goal.point.x, goal.point.y, goal.point.z};
  std::string problem;
  if (std::strcmp(frame, kReachGoalFrame) != 0) {
    problem = fmt::format("frame_id '{}' is not '{}'", config::Excerpt(frame, 64), kReachGoalFrame);
  } else if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) ||
             std::abs(p[0]) > kMaxReachPointM || std::abs(p[1]) > kMaxReachPointM ||
             std::abs(p[2]) > kMaxReachPointM) {
    problem = fmt::format("the point ({}, {}, {}) is not finite within ±{} m", p[0], p[1], p[2],
                          kMaxReachPointM);
  }
  if (!problem.empty()) {
    reach_goal_counters_.ignored.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn("cubreachd: dds: cubreach/reach_goal ignored: {}", problem);
    return;
  }
  Request request;
  request.command = Command::kReach;
  request.target = ReachTarget::kPoint;
  request.point = {p[0], p[1], p[2]};
  Forward(request, fmt::format("cubreach/reach_goal ({:.3f}, {:.3f}, {:.3f}) m", p[0], p[1], p[2]),
          &reach_goal_counters_);
}

void DdsCommandSubscriber::HandleTrajectory(const void* sample) {
  const auto& msg = *static_cast<const trajectory_msgs_msg_dds__JointTrajectory_*>(sample);
  trajectory_counters_.received.fetch_add(1, std::memory_order_relaxed);
  Request request;
  request.command = Command::kTrajectory;
  for (std::uint32_t i = 0; i < msg.joint_names._length; ++i) {
    const char* name = msg.joint_names._buffer[i];
    request.joint_names.emplace_back(name != nullptr ? name : "");
  }
  const auto values = [](const dds_sequence_double& s) {
    return std::vector<double>(s._buffer, s._buffer + s._length);
  };
  for (std::uint32_t i = 0; i < msg.points._length; ++i) {
    const trajectory_msgs_msg_dds__JointTrajectoryPoint_& p = msg.points._buffer[i];
    request.points.push_back({values(p.positions), values(p.velocities),
                              p.time_from_start.sec + p.time_from_start.nanosec * 1e-9});
  }
  // joint_trajectory_controller's stamp: 0 starts now; another is the trajectory's time 0 on
  // the wall clock: later, or earlier (then sampled that far along). One that ends in the past
  // or starts more than kMaxTrajectoryStartInS ahead is refused by the daemon's validation.
  const std::int64_t stamp_ns = ros2::NanosOf({msg.header.stamp.sec, msg.header.stamp.nanosec});
  if (stamp_ns != 0)
    request.start_in_s = static_cast<double>(stamp_ns - rt::RealtimeNanos()) * 1e-9;
  Forward(request,
          fmt::format("cubreach/joint_trajectory ({} joints, {} points)",
                      request.joint_names.size(), request.points.size()),
          &trajectory_counters_);
}

void DdsCommandSubscriber::Forward(const Request& request, const std::string& what,
                                   Counters* counters) {
  Request numbered = request;
  numbered.id = next_id_++;
  try {
    const nlohmann::json reply =
        nlohmann::json::parse(SendRequest(socket_, FormatRequest(numbered), 10000));
    if (reply.value("ok", false)) {
      counters->accepted.fetch_add(1, std::memory_order_relaxed);
      spdlog::info("cubreachd: dds: {}: accepted", what);
    } else {
      counters->refused.fetch_add(1, std::memory_order_relaxed);
      spdlog::warn("cubreachd: dds: {} refused: {}", what, reply.value("error", std::string("?")));
    }
  } catch (const std::exception& e) {
    counters->refused.fetch_add(1, std::memory_order_relaxed);
    spdlog::error("cubreachd: dds: {}: the control socket: {}", what, e.what());
  }
}

nlohmann::json DdsCommandSubscriber::CountersJson(const dds::Endpoint& endpoint,
                                                  const Counters& c) {
  return {{"topic", endpoint.topic_name()},
          {"received", c.received.load(std::memory_order_relaxed)},
          {"ignored", c.ignored.load(std::memory_order_relaxed)},
          {"accepted", c.accepted.load(std::memory_order_relaxed)},
          {"refused", c.refused.load(std::memory_order_relaxed)}};
}

nlohmann::json DdsCommandSubscriber::Status() const {
  return {{"reach_goal", CountersJson(*reach_goal_, reach_goal_counters_)},
          {"joint_trajectory", CountersJson(*trajectory_, trajectory_counters_)}};
}

}  // namespace cubreach::daemon
