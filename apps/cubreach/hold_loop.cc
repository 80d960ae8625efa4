#include "apps/cubreach/hold_loop.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <thread>

#include <fmt/format.h>

namespace cubreach::cli {

void SetLoopPriority(int priority, const char* who) {
  if (priority <= 0) return;
  sched_param param{};
  param.sched_priority = priority;
  if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e != 0) {
    fmt::print(stderr, "warning: SCHED_FIFO {} refused ({}): {} runs at normal priority\n",
               priority, std::strerror(e), who);
  }
}

void ReadUntilFresh(hal::Robot& robot, double period_s, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  hal::JointState state;
  while (std::chrono::steady_clock::now() < deadline) {
    robot.Step(static_cast<std::int64_t>(period_s * 1e9));
    std::this_thread::sleep_for(std::chrono::duration<double>(period_s));
    hal::FaultMask faults = hal::kNoFault;
    for (const std::string& name : robot.joint_group_names()) {
      hal::JointGroup* group = robot.joint_group(name);
      state.Resize(group->num_joints());
      group->Read(&state);
      faults |= state.any_fault();
    }
    if (faults == hal::kNoFault) return;
  }
}

double VelocityCap(const control::SetpointLimiterConfig& limits, double joint_max) {
  double cap = joint_max * limits.velocity_fraction;
  if (limits.max_velocity_deg_s > 0.0) {
    cap = std::min(cap, limits.max_velocity_deg_s * std::numbers::pi / 180.0);
  }
  return cap;
}

bool FaultGrace::Lasting(const std::string& fault) {
  const auto now = std::chrono::steady_clock::now();
  if (fault.empty()) {
    faulted_ = false;
    return false;
  }
  if (!faulted_) {
    faulted_ = true;
    since_ = now;
    ++passing_;
    return false;
  }
  return now - since_ > std::chrono::milliseconds(50);
}

std::string FaultGrace::Note() const {
  if (passing_ == 0) return "";
  return fmt::format("; {} passing fault{} (this process held up)", passing_,
                     passing_ == 1 ? "" : "s");
}

HoldLoop::HoldLoop(hal::Robot& robot, double period_s, OnFault on_fault)
    : robot_(robot), period_s_(period_s), on_fault_(std::move(on_fault)) {}

std::string HoldLoop::HoldEveryGroup() {
  for (const std::string& name : robot_.joint_group_names()) {
    hal::JointGroup* group = robot_.joint_group(name);
    if (!group->SupportsMode(hal::ControlMode::kPosition)) continue;  // a locked torso
    hal::Status status = group->Enable();
    for (int i = 0; i < 200 && status == hal::Status::kBusy; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      status = group->Enable();
    }
    if (status == hal::Status::kUnsupported) continue;
    if (status != hal::Status::kOk) {
      return fmt::format("{} could not be enabled: {}", group->name(), hal::ToString(status));
    }
    (void)group->Activate();
    hal::JointState state;
    state.Resize(group->num_joints());
    group->Read(&state);
    if (group->SetControlMode(hal::ControlMode::kPosition) != hal::Status::kOk ||
        group->WritePositions(state.position) != hal::Status::kOk) {
      return fmt::format("{} refused position mode at its measured posture", group->name());
    }
    groups_.push_back(group);
    targets_.push_back(state);
    readings_.push_back(state);
  }
  return "";
}

const hal::JointGroup* HoldLoop::find(const std::string& name, std::size_t* index) const {
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (groups_[g]->name() == name) {
      *index = g;
      return groups_[g];
    }
  }
  return nullptr;
}

std::string HoldLoop::Cycle() {
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    (void)groups_[g]->WritePositions(targets_[g].position);
  }
  robot_.Step(static_cast<std::int64_t>(period_s_ * 1e9));
  std::this_thread::sleep_for(std::chrono::duration<double>(period_s_));
  std::string fault;
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    groups_[g]->Read(&readings_[g]);
    for (std::size_t j = 0; j < readings_[g].faults.size() && fault.empty(); ++j) {
      if (readings_[g].faults[j] != hal::kNoFault) {
        fault = fmt::format("{} {}: {}", groups_[g]->name(), groups_[g]->joint_names()[j],
                            hal::DescribeFaults(readings_[g].faults[j]));
      }
    }
  }
  return fault;
}

void HoldLoop::CycleOrFail(const std::string& step) {
  const std::string fault = Cycle();
  if (grace_.Lasting(fault)) on_fault_(step, fault + " (for 50 ms)");
}

void HoldLoop::CycleFor(std::chrono::duration<double> duration, const std::string& step) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(duration);
  while (std::chrono::steady_clock::now() < end) CycleOrFail(step);
}

void HoldLoop::Ramp(std::size_t g, const std::vector<double>& goal, double speed,
                    std::chrono::duration<double> dwell, const std::string& step) {
  const std::vector<double> from = targets_[g].position;
  double furthest = 0.0;
  for (std::size_t j = 0; j < from.size(); ++j) {
    furthest = std::max(furthest, std::abs(goal[j] - from[j]));
  }
  const auto begin = std::chrono::steady_clock::now();
  const double duration_s = furthest / speed;
  while (true) {
    const double t =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
    const double f = duration_s > 0.0 ? std::min(1.0, t / duration_s) : 1.0;
    for (std::size_t j = 0; j < from.size(); ++j) {
      targets_[g].position[j] = from[j] + f * (goal[j] - from[j]);
    }
    CycleOrFail(step);
    if (f >= 1.0) break;
  }
  CycleFor(dwell, step);
}

}  // namespace cubreach::cli
