#include "hal/fake/fake_robot.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include <fmt/format.h>

#include "core/config_checks.h"

namespace cubreach::hal::fake {

namespace {
bool AllFinite(std::span<const double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}
}  // namespace

FakeJointGroup::FakeJointGroup(std::string name, const FakeGroupOptions& options)
    : name_(std::move(name)), time_constant_s_(options.time_constant_s) {
  const auto n = static_cast<std::size_t>(options.num_joints);
  for (std::size_t i = 0; i < n; ++i) joint_names_.push_back(fmt::format("{}_{}", name_, i));
  limits_.assign(n, JointLimits{options.min_position, options.max_position, options.max_velocity});
  const double home = std::clamp(0.0, options.min_position, options.max_position);
  position_.assign(n, home);
  velocity_.assign(n, 0.0);
  command_.assign(n, home);
  velocity_command_.assign(n, 0.0);
  reference_velocity_.assign(n, options.max_velocity);
  faults_.assign(n, kNoFault);
}

Status FakeJointGroup::Read(JointState* state) {
  if (state->position.size() != position_.size()) return Status::kInvalidArgument;
  std::copy(position_.begin(), position_.end(), state->position.begin());
  std::copy(velocity_.begin(), velocity_.end(), state->velocity.begin());
  std::copy(faults_.begin(), faults_.end(), state->faults.begin());
  state->stamp_ns = stamp_ns_;
  return state->any_fault() == kNoFault ? Status::kOk : Status::kFault;
}

Status FakeJointGroup::WritePositions(std::span<const double> positions) {
  if (positions.size() != position_.size() || !AllFinite(positions)) return Status::kInvalidArgument;
  if (!enabled_) return Status::kNotEnabled;
  if (mode_ != ControlMode::kPosition && mode_ != ControlMode::kDirect) return Status::kUnsupported;
  std::copy(positions.begin(), positions.end(), command_.begin());
  ++commands_written_;
  return Status::kOk;
}

Status FakeJointGroup::WriteVelocities(std::span<const double> velocities) {
  if (velocities.size() != position_.size() || !AllFinite(velocities)) return Status::kInvalidArgument;
  if (!enabled_) return Status::kNotEnabled;
  if (mode_ != ControlMode::kVelocity) return Status::kUnsupported;
  std::copy(velocities.begin(), velocities.end(), velocity_command_.begin());
  ++commands_written_;
  return Status::kOk;
}

Status FakeJointGroup::SetReferenceVelocities(std::span<const double> velocities) {
  if (velocities.size() != position_.size() || !AllFinite(velocities)) return Status::kInvalidArgument;
  for (std::size_t i = 0; i < velocities.size(); ++i) {
    reference_velocity_[i] = std::clamp(std::abs(velocities[i]), 0.0, limits_[i].max_velocity);
  }
  return Status::kOk;
}

Status FakeJointGroup::SetControlMode(ControlMode mode) {
  mode_ = mode;
  std::copy(position_.begin(), position_.end(), command_.begin());  // hold where it is
  std::fill(velocity_command_.begin(), velocity_command_.end(), 0.0);
  return Status::kOk;
}

Status FakeJointGroup::Enable() {
  enabled_ = true;
  return Status::kOk;
}

Status FakeJointGroup::Disable() {
  enabled_ = false;
  mode_ = ControlMode::kIdle;
  return Status::kOk;
}

void FakeJointGroup::SetPositions(std::span<const double> positions) {
  std::copy(positions.begin(), positions.end(), position_.begin());
  std::copy(positions.begin(), positions.end(), command_.begin());
}

void FakeJointGroup::Advance(double dt, std::int64_t now_ns) {
  stamp_ns_ = now_ns;
  for (std::size_t i = 0; i < position_.size(); ++i) {
    double speed = 0.0;
    const double vmax = limits_[i].max_velocity;
    if (enabled_) {
      switch (mode_) {
        case ControlMode::kIdle: break;
        case ControlMode::kPosition: {
          const double error = command_[i] - position_[i];
          const double step = std::min(std::abs(error), reference_velocity_[i] * dt);
          speed = (error >= 0 ? step : -step) / dt;
          break;
        }
        case ControlMode::kDirect:
          speed = (command_[i] - position_[i]) * (1.0 - std::exp(-dt / time_constant_s_)) / dt;
          break;
        case ControlMode::kVelocity: speed = velocity_command_[i]; break;
      }
    }
    speed = std::clamp(speed, -vmax, vmax);
    const double next = std::clamp(position_[i] + speed * dt, limits_[i].min_position,
                                   limits_[i].max_position);
    velocity_[i] = (next - position_[i]) / dt;
    position_[i] = next;
  }
}

Status FakeStereoCamera::Grab(StereoFrame* frame, std::int64_t timeout_ns) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(timeout_ns);
  while (true) {
    {
      std::lock_guard lock(mutex_);
      if (!connected_) return Status::kFault;
      while (!queue_.empty() && queue_.front().sequence <= frame->sequence) queue_.pop_front();
      if (!queue_.empty()) {
        *frame = std::move(queue_.front());
        queue_.pop_front();
        return Status::kOk;
      }
    }
    if (std::chrono::steady_clock::now() >= deadline) return Status::kTimeout;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}

void FakeStereoCamera::Push(StereoFrame frame) {
  std::lock_guard lock(mutex_);
  frame.sequence = next_sequence_++;
  queue_.push_back(std::move(frame));
}

FakeRobot::FakeRobot(const FakeRobotOptions& options) : Robot("fake") {
  for (const auto& [name, group_options] : options.groups) {
    auto group = std::make_unique<FakeJointGroup>(name, group_options);
    fake_groups_.push_back(group.get());
    AddJointGroup(std::move(group));
  }
  if (options.cameras) SetCameras(std::make_unique<FakeStereoCamera>());
}

void FakeRobot::Step(std::int64_t period_ns) {
  now_ns_ += period_ns;
  for (FakeJointGroup* group : fake_groups_) group->Advance(static_cast<double>(period_ns) * 1e-9, now_ns_);
}

FakeJointGroup* FakeRobot::fake_group(std::string_view name) const {
  return dynamic_cast<FakeJointGroup*>(joint_group(name));
}

FakeStereoCamera* FakeRobot::fake_cameras() const { return dynamic_cast<FakeStereoCamera*>(cameras()); }

void RegisterBackend() {
  Robots().Register(MakeEntry<Robot, FakeRobotOptions>(
      "fake", "first-order fake joints and pushed camera frames, for unit tests",
      [](const FakeRobotOptions& options) { return std::make_unique<FakeRobot>(options); }));
}

}  // namespace cubreach::hal::fake

namespace cubreach::config {
using hal::fake::FakeGroupOptions;
using hal::fake::FakeRobotOptions;

void Schema<FakeGroupOptions>::Describe(Fields<FakeGroupOptions>* f) {
  f->Add("num_joints", &FakeGroupOptions::num_joints, "Joints in the group", Range{1, 32});
  f->Add("min_position", &FakeGroupOptions::min_position, "Lower limit of every joint [rad]");
  f->Add("max_position", &FakeGroupOptions::max_position, "Upper limit of every joint [rad]");
  f->Add("max_velocity", &FakeGroupOptions::max_velocity, "Speed limit [rad/s]", Positive{});
  f->Add("time_constant_s", &FakeGroupOptions::time_constant_s,
         "First-order lag of direct-mode tracking [s]", Positive{});
  f->Validate([](const FakeGroupOptions& o) -> std::optional<Problem> {
    if (o.min_position < o.max_position) return std::nullopt;
    return Problem{"max_position", fmt::format("expected max_position > min_position ({})",
                                               o.min_position)};
  });
}

void Schema<FakeRobotOptions>::Describe(Fields<FakeRobotOptions>* f) {
  // cubreachd monitors, and so runs, at most control::kMaxMonitoredGroups (8) groups; hal cannot
  // see control, so tests/hal/fake_robot_test.cc ties the two figures.
  f->Add("groups", &FakeRobotOptions::groups, "Joint groups by name (at most 8)", NonEmpty{},
         MaxSize{8, "groups cubreachd runs"});
  f->Add("cameras", &FakeRobotOptions::cameras, "Provide fake stereo cameras");
}
}  // namespace cubreach::config
