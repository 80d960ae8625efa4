#include "sim/sim_robot.h"

#include <algorithm>
#include <cmath>

namespace cubreach::sim {

namespace {
bool AllFinite(std::span<const double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}
}  // namespace

SimJointGroup::SimJointGroup(std::shared_ptr<Simulation> simulation, std::size_t group)
    : simulation_(std::move(simulation)),
      group_(group),
      info_(simulation_->group_info(group)),
      command_(simulation_->initial_command(group)),
      lifecycle_(command_.enabled ? hal::Lifecycle::kActive : hal::Lifecycle::kInactive) {}

bool SimJointGroup::SupportsMode(hal::ControlMode mode) const {
  return mode == hal::ControlMode::kIdle || !info_.locked;
}

hal::Status SimJointGroup::Read(hal::JointState* state) {
  const std::size_t n = info_.joint_names.size();
  if (state->position.size() != n || state->velocity.size() != n || state->faults.size() != n) {
    return hal::Status::kInvalidArgument;
  }
  simulation_->ReadState(group_, &state_);
  std::copy_n(state_.position.begin(), n, state->position.begin());
  std::copy_n(state_.velocity.begin(), n, state->velocity.begin());
  std::copy_n(state_.faults.begin(), n, state->faults.begin());
  state->stamp_ns = state_.stamp_ns;
  // Back from error only to inactive: the group rejoins by Activate.
  if (!simulation_->healthy()) {
    lifecycle_ = hal::Lifecycle::kError;
  } else if (lifecycle_ == hal::Lifecycle::kError) {
    lifecycle_ = hal::Lifecycle::kInactive;
  }
  return state->any_fault() == hal::kNoFault ? hal::Status::kOk : hal::Status::kFault;
}

hal::Status SimJointGroup::WritePositions(std::span<const double> positions) {
  if (positions.size() != info_.joint_names.size() || !AllFinite(positions)) {
    return hal::Status::kInvalidArgument;
  }
  if (!simulation_->healthy() || lifecycle_ == hal::Lifecycle::kError) return hal::Status::kFault;
  if (!command_.enabled || lifecycle_ != hal::Lifecycle::kActive) return hal::Status::kNotEnabled;
  if (command_.mode != hal::ControlMode::kPosition && command_.mode != hal::ControlMode::kDirect) {
    return hal::Status::kUnsupported;
  }
  std::copy(positions.begin(), positions.end(), command_.position.begin());
  ++command_.position_serial;
  Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::WriteVelocities(std::span<const double> velocities) {
  if (velocities.size() != info_.joint_names.size() || !AllFinite(velocities)) {
    return hal::Status::kInvalidArgument;
  }
  if (!simulation_->healthy() || lifecycle_ == hal::Lifecycle::kError) return hal::Status::kFault;
  if (!command_.enabled || lifecycle_ != hal::Lifecycle::kActive) return hal::Status::kNotEnabled;
  if (command_.mode != hal::ControlMode::kVelocity) return hal::Status::kUnsupported;
  std::copy(velocities.begin(), velocities.end(), command_.velocity.begin());
  ++command_.velocity_serial;
  Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::SetReferenceVelocities(std::span<const double> velocities) {
  if (velocities.size() != info_.joint_names.size() || !AllFinite(velocities)) {
    return hal::Status::kInvalidArgument;
  }
  if (info_.locked) return hal::Status::kUnsupported;
  for (std::size_t i = 0; i < velocities.size(); ++i) {
    command_.reference_velocity[i] =
        std::min(std::abs(velocities[i]), info_.limits[i].max_velocity);
  }
  ++command_.reference_serial;
  Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::SetControlMode(hal::ControlMode mode) {
  if (!SupportsMode(mode)) return hal::Status::kUnsupported;
  if (info_.locked) return hal::Status::kOk;  // idle: a locked group never moves anyway
  // Idle is taken in every state (a fault's safe state may ask it of a group in error).
  if (lifecycle_ == hal::Lifecycle::kError && mode != hal::ControlMode::kIdle) {
    return hal::Status::kFault;
  }
  command_.mode = mode;
  ++command_.mode_serial;
  // Inactive: recorded; Activate publishes it.
  if (lifecycle_ == hal::Lifecycle::kActive || mode == hal::ControlMode::kIdle) Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::Activate() {
  if (const auto answer = hal::ActivateAnswerOutsideInactive(lifecycle_)) return *answer;
  if (info_.locked) return hal::Status::kUnsupported;
  if (!command_.enabled) return hal::Status::kNotEnabled;
  // The set-points from the measured positions: a direct-mode set-point written before the
  // group went inactive would make the joint jump back to it.
  const std::size_t n = info_.joint_names.size();
  simulation_->ReadState(group_, &state_);
  std::copy_n(state_.position.begin(), n, command_.position.begin());
  std::fill_n(command_.velocity.begin(), n, 0.0);
  ++command_.position_serial;
  ++command_.velocity_serial;
  ++command_.mode_serial;
  lifecycle_ = hal::Lifecycle::kActive;
  Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::Deactivate() {
  if (lifecycle_ == hal::Lifecycle::kActive) lifecycle_ = hal::Lifecycle::kInactive;
  return hal::Status::kOk;
}

hal::Status SimJointGroup::Enable() {
  if (info_.locked) return hal::Status::kUnsupported;
  if (!simulation_->healthy()) return hal::Status::kFault;
  command_.enabled = true;
  if (lifecycle_ == hal::Lifecycle::kInactive) lifecycle_ = hal::Lifecycle::kActive;
  ++command_.mode_serial;
  Publish();
  return hal::Status::kOk;
}

hal::Status SimJointGroup::Disable() {
  command_.enabled = false;
  command_.mode = hal::ControlMode::kIdle;
  if (lifecycle_ == hal::Lifecycle::kActive) lifecycle_ = hal::Lifecycle::kInactive;
  ++command_.mode_serial;
  if (!info_.locked) Publish();
  return hal::Status::kOk;
}

bool SimJointGroup::motion_done() {
  simulation_->ReadState(group_, &state_);
  return state_.motion_done;
}

SimStereoCamera::SimStereoCamera(std::shared_ptr<Simulation> simulation)
    : simulation_(std::move(simulation)) {}

hal::CameraIntrinsics SimStereoCamera::intrinsics(hal::Eye) const {
  return simulation_->scene().eye_intrinsics;
}

hal::Status SimStereoCamera::Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) {
  return simulation_->WaitFrame(frame->sequence, timeout_ns, frame, nullptr);
}

hal::Status SimStereoCamera::GrabWithTruth(hal::StereoFrame* frame, GroundTruth* truth,
                                           std::int64_t timeout_ns) {
  return simulation_->WaitFrame(frame->sequence, timeout_ns, frame, truth);
}

SimRobot::SimRobot(std::shared_ptr<Simulation> simulation)
    : hal::Robot("sim"), simulation_(std::move(simulation)) {
  for (std::size_t g = 0; g < simulation_->num_groups(); ++g) {
    AddJointGroup(std::make_unique<SimJointGroup>(simulation_, g));
  }
  if (simulation_->options().render) {
    auto cameras = std::make_unique<SimStereoCamera>(simulation_);
    sim_cameras_ = cameras.get();
    SetCameras(std::move(cameras));
  }
}

SimRobot::~SimRobot() = default;

std::unique_ptr<SimRobot> MakeSimRobot(std::shared_ptr<Simulation> simulation) {
  return std::make_unique<SimRobot>(std::move(simulation));
}

std::unique_ptr<SimRobot> MakeSimRobot(const SimBackendOptions& options) {
  Scenario scenario = options.scenario.empty() ? Scenario{} : LoadScenario(options.scenario);
  SimulationOptions sim_options;
  sim_options.paced = options.paced;
  sim_options.real_time_factor = options.real_time_factor;
  sim_options.render = options.render;
  sim_options.render_thread = options.render_thread;
  auto simulation = std::make_shared<Simulation>(scenario, sim_options);
  auto robot = MakeSimRobot(simulation);
  simulation->Start();
  return robot;
}

void RegisterBackend() {
  hal::Robots().Register(hal::MakeEntry<hal::Robot, SimBackendOptions>(
      "sim",
      "ODE simulation of the iCub arm and head with rendered stereo cameras, in this process",
      [](const SimBackendOptions& options) -> std::unique_ptr<hal::Robot> {
        return MakeSimRobot(options);
      }));
}

}  // namespace cubreach::sim

namespace cubreach::config {
void Schema<sim::SimBackendOptions>::Describe(Fields<sim::SimBackendOptions>* f) {
  using O = sim::SimBackendOptions;
  f->Add("scenario", &O::scenario, "Scenario file (config/scenarios/*.yaml); empty = built-in");
  f->Add("paced", &O::paced, "Step on a thread paced to the wall clock instead of lock-step");
  f->Add("real_time_factor", &O::real_time_factor,
         "When paced: simulated seconds per wall-clock second", Range{0.01, 1000.0});
  f->Add("render", &O::render, "Render the eye cameras");
  f->Add("render_thread", &O::render_thread,
         "In lock-step, render on a thread of its own beside the physics (every frame, delivered "
         "later)");
  f->Validate([](const O& o) -> std::optional<Problem> {
    if (o.scenario.empty() || std::filesystem::exists(o.scenario)) return std::nullopt;
    return Problem{"scenario", fmt::format("no scenario file '{}'", o.scenario.string())};
  });
}
}  // namespace cubreach::config
