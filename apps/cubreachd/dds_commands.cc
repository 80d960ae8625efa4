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

namespace cubreach::daemon {

DdsCommandSubscriber::DdsCommandSubscriber(const dds::Participant& participant,
                                           std::filesystem::path socket)
    : socket_(std::move(socket)),
      reach_goal_(std::make_unique<dds::Endpoint>(
          participant, dds::Endpoint::Kind::kReader, "cubreach/reach_goal",
          &geometry_msgs_msg_dds__PointStamped__desc, ros2::TypeOf<ros2::PointStamped>().type_hash,
          dds::kDefaultQos)) {}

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
    const dds_return_t n = dds_take(reach_goal_->handle(), samples, info, 1, 1);
    if (n > 0) {
      if (info[0].valid_data) HandleReachGoal(samples[0]);
      dds_return_loan(reach_goal_->handle(), samples, n);
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void DdsCommandSubscriber::HandleReachGoal(const void* sample) {
  const auto& goal = *static_cast<const geometry_msgs_msg_dds__PointStamped_*>(sample);
  received_.fetch_add(1, std::memory_order_relaxed);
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
    ignored_.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn("cubreachd: dds: cubreach/reach_goal ignored: {}", problem);
    return;
  }
  Request request;
  request.id = next_id_++;
  request.command = Command::kReach;
  request.target = ReachTarget::kPoint;
  request.point = {p[0], p[1], p[2]};
  try {
    const nlohmann::json reply =
        nlohmann::json::parse(SendRequest(socket_, FormatRequest(request), 10000));
    if (reply.value("ok", false)) {
      accepted_.fetch_add(1, std::memory_order_relaxed);
      spdlog::info("cubreachd: dds: cubreach/reach_goal ({:.3f}, {:.3f}, {:.3f}) m: reaching", p[0],
                   p[1], p[2]);
    } else {
      refused_.fetch_add(1, std::memory_order_relaxed);
      spdlog::warn("cubreachd: dds: cubreach/reach_goal ({:.3f}, {:.3f}, {:.3f}) m refused: {}",
                   p[0], p[1], p[2], reply.value("error", std::string("?")));
    }
  } catch (const std::exception& e) {
    refused_.fetch_add(1, std::memory_order_relaxed);
    spdlog::error("cubreachd: dds: cubreach/reach_goal: the control socket: {}", e.what());
  }
}

nlohmann::json DdsCommandSubscriber::Status() const {
  return {{"reach_goal",
           {{"topic", reach_goal_->topic_name()},
            {"received", received_.load(std::memory_order_relaxed)},
            {"ignored", ignored_.load(std::memory_order_relaxed)},
            {"accepted", accepted_.load(std::memory_order_relaxed)},
            {"refused", refused_.load(std::memory_order_relaxed)}}}};
}

}  // namespace cubreach::daemon
