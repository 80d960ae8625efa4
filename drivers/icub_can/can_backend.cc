#include "drivers/icub_can/can_backend.h"

#include <pthread.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "drivers/icub_can/bus_load.h"
#include "drivers/socketcan/raw_socket.h"
#include "drivers/socketcan/replay_bus.h"
#include "hal/backend_registry.h"
#include "rt/clock.h"

namespace cubreach::icub_can {

namespace {

bool AllFinite(std::span<const double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

std::int16_t SaturateI16(double v) {
  if (!(v > std::numeric_limits<std::int16_t>::min())) return std::numeric_limits<std::int16_t>::min();
  if (v >= std::numeric_limits<std::int16_t>::max()) return std::numeric_limits<std::int16_t>::max();
  return static_cast<std::int16_t>(std::lround(v));
}

AxisAddress AddressOf(const JointConfig& j) {
  return AxisAddress{static_cast<std::uint8_t>(j.board), static_cast<std::uint8_t>(j.axis)};
}

}  // namespace

CanJointGroup::CanJointGroup(std::string name, const GroupConfig& config, HostBus* bus)
    : name_(std::move(name)),
      bus_(bus),
      period_ns_(static_cast<std::int64_t>(bus->config().command_period_s * 1e9)) {
  // The HostBus owns its copy of the config: point into it so the joints outlive `config`.
  const GroupConfig& own = bus_->config().groups.at(name_);
  (void)config;
  for (const JointConfig& j : own.joints) {
    joints_.push_back(&j);
    joint_names_.push_back(j.name);
    limits_.push_back(hal::JointLimits{j.min_deg * kRadPerDeg, j.max_deg * kRadPerDeg,
                                       j.max_velocity_deg_s * kRadPerDeg});
    reference_speed_.push_back(j.reference_speed_deg_s * kRadPerDeg);
  }
  const std::size_t n = joints_.size();
  position_command_.assign(n, 0.0);
  velocity_command_.assign(n, 0.0);
  last_target_ticks_.assign(n, 0);
  last_speed_.assign(n, 0);
  target_sent_.assign(n, false);
  tx_.assign(n, Frame{});
}

bool CanJointGroup::SupportsMode(hal::ControlMode mode) const {
  switch (mode) {
    case hal::ControlMode::kIdle:
    case hal::ControlMode::kPosition:
    case hal::ControlMode::kDirect:
    case hal::ControlMode::kVelocity: return true;
  }
  return false;
}

std::uint8_t CanJointGroup::ModeByte(hal::ControlMode mode) {
  switch (mode) {
    case hal::ControlMode::kIdle: return mode::kIdle;
    case hal::ControlMode::kPosition: return mode::kPosition;
    case hal::ControlMode::kDirect: return mode::kDirect;
    case hal::ControlMode::kVelocity: return mode::kVelocity;
  }
  return mode::kIdle;
}

hal::Status CanJointGroup::Read(hal::JointState* state) {
  if (state->position.size() != joints_.size()) return hal::Status::kInvalidArgument;
  bus_->Poll();
  const std::int64_t now = bus_->last_poll_ns();
  std::int64_t newest = 0;
  hal::FaultMask any = hal::kNoFault;
  bool lost = false;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const JointConfig& j = *joints_[i];
    const AxisState& a = bus_->axis(j);
    state->position[i] = TicksToRadians(a.position_ticks, j);
    state->velocity[i] = TicksPerSecondToRadPerSecond(a.velocity_ticks_s, j);
    hal::FaultMask faults = bus_->Faults(j, now);
    // Lost, or heard again for the recovery thread to configure again.
    bus_->NoteSilence(j.board, (faults & hal::kFaultSilent) != 0);
    if (bus_->link(j.board) != BoardLink::kUp) {
      lost = true;
      // Heard but not configured again: it takes no command from this group yet.
      if ((faults & hal::kFaultSilent) == 0) faults |= hal::kFaultCommunication;
    }
    state->faults[i] = faults;
    any |= faults;
    newest = std::max(newest, a.position_stamp_ns);
  }
  state->stamp_ns = newest;
  // Back from error only to inactive: the group rejoins by Activate, never by itself.
  if (lost) {
    lifecycle_ = hal::Lifecycle::kError;
  } else if (lifecycle_ == hal::Lifecycle::kError) {
    lifecycle_ = hal::Lifecycle::kInactive;
  }
  return any == hal::kNoFault ? hal::Status::kOk : hal::Status::kFault;
}

hal::Status CanJointGroup::Emit(std::int64_t now_ns) {
  // Latest value wins: at most one frame per joint per command period, whatever the loop rate
  // (the bus-load check assumed exactly that). A quarter-period margin absorbs loop jitter.
  if (last_emit_ns_ != 0 && now_ns - last_emit_ns_ < period_ns_ - period_ns_ / 4) {
    return hal::Status::kOk;
  }
  last_emit_ns_ = now_ns;
  ++command_cycles_;
  const int shift = bus_->config().velocity_shift;
  std::size_t count = 0;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const JointConfig& j = *joints_[i];
    const AxisAddress to = AddressOf(j);
    switch (mode_) {
      case hal::ControlMode::kDirect:
        tx_[count++] = Encode(SetCommandPosition{to, RadiansToTicks(position_command_[i], j)});
        break;
      case hal::ControlMode::kPosition: {
        const std::int32_t target = RadiansToTicks(position_command_[i], j);
        // The firmware's unit is 10 ticks/s (its trajectory lasts 100·|Δ|/speed ms).
        const double ticks_s = std::abs(RadPerSecondToTicksPerSecond(reference_speed_[i], j));
        const std::int16_t speed = std::max<std::int16_t>(1, SaturateI16(ticks_s / 10.0));
        if (target_sent_[i] && target == last_target_ticks_[i] && speed == last_speed_[i] &&
            !bus_->config().position_move_every_cycle) {
          break;
        }
        tx_[count++] = Encode(PositionMove{to, target, speed});
        target_sent_[i] = true;
        last_target_ticks_[i] = target;
        last_speed_[i] = speed;
        break;
      }
      case hal::ControlMode::kVelocity: {
        const double factor = static_cast<double>(1 << shift);
        const double ticks_s = RadPerSecondToTicksPerSecond(velocity_command_[i], j);
        const double accel_ticks_s2 =
            10.0 * std::abs(RadPerSecondToTicksPerSecond(limits_[i].max_velocity, j));
        const std::int16_t accel = std::max<std::int16_t>(1, SaturateI16(factor * accel_ticks_s2 / 1e6));
        tx_[count++] = Encode(VelocityMove{to, SaturateI16(factor * ticks_s / 1000.0), accel});
        break;
      }
      case hal::ControlMode::kIdle: break;
    }
  }
  if (count == 0) return hal::Status::kOk;
  const socketcan::BatchResult r = bus_->SendBatch(std::span<const Frame>(tx_.data(), count));
  bus_->NoteCommandCycle(!r.all_sent());
  if (r.errors > 0) {
    // A refused POSITION_MOVE must go out again next period.
    std::fill(target_sent_.begin(), target_sent_.end(), false);
  }
  return r.dropped + r.errors > 0 ? hal::Status::kBusy : hal::Status::kOk;
}

hal::Status CanJointGroup::WritePositions(std::span<const double> positions) {
  if (positions.size() != joints_.size() || !AllFinite(positions)) {
    return hal::Status::kInvalidArgument;
  }
  if (lifecycle_ == hal::Lifecycle::kError) return hal::Status::kFault;
  if (!enabled_ || lifecycle_ != hal::Lifecycle::kActive) return hal::Status::kNotEnabled;
  if (mode_ != hal::ControlMode::kPosition && mode_ != hal::ControlMode::kDirect) {
    return hal::Status::kUnsupported;
  }
  std::copy(positions.begin(), positions.end(), position_command_.begin());
  return Emit(rt::MonotonicNanos());
}

hal::Status CanJointGroup::WriteVelocities(std::span<const double> velocities) {
  if (velocities.size() != joints_.size() || !AllFinite(velocities)) {
    return hal::Status::kInvalidArgument;
  }
  if (lifecycle_ == hal::Lifecycle::kError) return hal::Status::kFault;
  if (!enabled_ || lifecycle_ != hal::Lifecycle::kActive) return hal::Status::kNotEnabled;
  if (mode_ != hal::ControlMode::kVelocity) return hal::Status::kUnsupported;
  for (std::size_t i = 0; i < velocities.size(); ++i) {
    velocity_command_[i] = std::clamp(velocities[i], -limits_[i].max_velocity, limits_[i].max_velocity);
  }
  return Emit(rt::MonotonicNanos());
}

hal::Status CanJointGroup::SetReferenceVelocities(std::span<const double> velocities) {
  if (velocities.size() != joints_.size() || !AllFinite(velocities)) {
    return hal::Status::kInvalidArgument;
  }
  for (std::size_t i = 0; i < velocities.size(); ++i) {
    reference_speed_[i] = std::clamp(std::abs(velocities[i]), 1e-6, limits_[i].max_velocity);
  }
  return hal::Status::kOk;
}

hal::Status CanJointGroup::SendModeToAll(hal::ControlMode mode) {
  bool refused = false;
  for (const JointConfig* j : joints_) {
    const socketcan::SendResult r = bus_->Send(Encode(icub_can::SetControlMode{AddressOf(*j), ModeByte(mode)}));
    refused |= r == socketcan::SendResult::kDropped || r == socketcan::SendResult::kError;
  }
  return refused ? hal::Status::kBusy : hal::Status::kOk;
}

hal::Status CanJointGroup::SetControlMode(hal::ControlMode mode) {
  if (!SupportsMode(mode)) return hal::Status::kUnsupported;
  // Idle is taken in every state: it is what a fault's safe state may ask of a group in error.
  if (lifecycle_ == hal::Lifecycle::kError && mode != hal::ControlMode::kIdle) {
    return hal::Status::kFault;
  }
  mode_ = mode;
  // The firmware holds where the joint is on a mode change; start from there too, so that the
  // first set-points are not stale ones.
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    position_command_[i] = TicksToRadians(bus_->axis(*joints_[i]).position_ticks, *joints_[i]);
    velocity_command_[i] = 0.0;
    target_sent_[i] = false;
  }
  last_emit_ns_ = 0;
  if (!enabled_) return hal::Status::kOk;
  // Inactive: recorded; Activate sends it.
  if (lifecycle_ != hal::Lifecycle::kActive && mode != hal::ControlMode::kIdle) {
    return hal::Status::kOk;
  }
  return SendModeToAll(mode);
}

hal::Status CanJointGroup::Activate() {
  if (const auto answer = hal::ActivateAnswerOutsideInactive(lifecycle_)) return *answer;
  if (!enabled_) return hal::Status::kNotEnabled;
  lifecycle_ = hal::Lifecycle::kActive;
  // The set-points from the measured positions, and the mode sent again: a board configured
  // again may have restarted (idle), and one that was only cut off holds where it is.
  return SetControlMode(mode_);
}

hal::Status CanJointGroup::Deactivate() {
  if (lifecycle_ == hal::Lifecycle::kActive) lifecycle_ = hal::Lifecycle::kInactive;
  return hal::Status::kOk;
}

hal::Status CanJointGroup::Enable() {
  enabled_ = true;
  if (lifecycle_ == hal::Lifecycle::kError) return hal::Status::kFault;
  lifecycle_ = hal::Lifecycle::kActive;
  if (mode_ == hal::ControlMode::kIdle) return hal::Status::kOk;
  const std::int64_t since = rt::MonotonicNanos();
  const std::int64_t deadline = since + static_cast<std::int64_t>(bus_->config().status_timeout_s * 1e9);
  bus_->Poll();
  std::vector<bool> already(joints_.size());  // a board already in the mode sends no new STATUS
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    already[i] = bus_->axis(*joints_[i]).mode == ModeByte(mode_);
  }
  SetControlMode(mode_);
  if (bus_->passive()) return hal::Status::kOk;
  hal::Status status = hal::Status::kOk;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const JointConfig* j = joints_[i];
    if (already[i]) continue;
    if (!bus_->WaitForMode(*j, ModeByte(mode_), since, deadline)) {
      status = bus_->axis(*j).mode == mode::kHwFault ? hal::Status::kFault : hal::Status::kTimeout;
    }
  }
  return status;
}

hal::Status CanJointGroup::Disable() {
  mode_ = hal::ControlMode::kIdle;
  enabled_ = false;
  if (lifecycle_ == hal::Lifecycle::kActive) lifecycle_ = hal::Lifecycle::kInactive;
  const std::int64_t since = rt::MonotonicNanos();
  const std::int64_t deadline = since + static_cast<std::int64_t>(bus_->config().status_timeout_s * 1e9);
  SendModeToAll(hal::ControlMode::kIdle);
  if (bus_->passive()) return hal::Status::kOk;
  hal::Status status = hal::Status::kOk;
  for (const JointConfig* j : joints_) {
    const std::uint8_t m = bus_->axis(*j).mode;
    if (m == mode::kHwFault || m == mode::kIdle) continue;  // hwFault stays so until forceIdle
    if (!bus_->WaitForMode(*j, mode::kIdle, since, deadline)) status = hal::Status::kTimeout;
  }
  return status;
}

std::unique_ptr<socketcan::Bus> OpenSocketCan(const BusConfig& bus) {
  socketcan::SocketOptions o;
  o.interface = bus.interface;
  // Everything of the motor-control classes 0 and 1 plus the bootloader, as the reference
  // driver's non-strict acceptance filters; other classes (sensors, skin) stay in the kernel.
  o.filters = {{0x000, 0x600, false}, {0x700, 0x700, false}};
  o.tx_queue_frames = static_cast<std::size_t>(bus.tx_queue_frames);
  return std::make_unique<socketcan::RawSocket>(o);
}

CanRobot::CanRobot(const CanBackendOptions& options, const BusFactory& factory,
                   HostBusOptions bus_options, std::string backend)
    : hal::Robot(std::move(backend)), startup_timeout_s_(options.startup_timeout_s) {
  if (!bus_options.passive) {
    for (const BusConfig& bus : options.buses) CheckBusLoad(bus);
  }
  for (const BusConfig& bus : options.buses) {
    buses_.push_back(std::make_unique<HostBus>(bus, factory(bus), bus_options));
  }
  for (auto& host : buses_) host->Open();
  for (auto& host : buses_) {
    for (const auto& [name, group] : host->config().groups) {
      auto g = std::make_unique<CanJointGroup>(name, group, host.get());
      groups_.push_back(g.get());
      AddJointGroup(std::move(g));
    }
  }
  recovery_ = std::thread([this] { RunRecovery(); });
}

void CanRobot::RunRecovery() {
  pthread_setname_np(pthread_self(), "can-recovery");
  while (!stop_recovery_.load(std::memory_order_acquire)) {
    for (auto& host : buses_) {
      if (host->passive()) continue;
      std::string errors;
      for (int address : host->RestoreHeardBoards(&errors)) {
        boards_restored_.fetch_add(1);
        spdlog::info(
            "can: {} board {} heard again and configured again (gains, limits, broadcasts): "
            "its joint groups rejoin when activated",
            host->config().interface, address);
      }
      if (!errors.empty()) spdlog::warn("can: {} (tried again when heard)", errors);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

CanRobot::~CanRobot() {
  stop_recovery_.store(true, std::memory_order_release);
  if (recovery_.joinable()) recovery_.join();
  for (auto& host : buses_) {
    try {
      host->CloseRecording();
    } catch (const std::exception&) {  // nothing more to do at teardown; the .part file stays
    }
  }
}

void CanRobot::Step(std::int64_t period_ns) {
  (void)period_ns;
  for (auto& host : buses_) host->Flush();
}

std::size_t CanRobot::num_boards() const {
  std::size_t n = 0;
  for (const auto& host : buses_) n += UsedAddresses(host->config()).size();
  return n;
}

BoardWait CanRobot::WaitForBoards() {
  BoardWait wait;
  wait.boards = num_boards();
  const double timeout_s = startup_timeout_s_;
  const std::int64_t start = rt::MonotonicNanos();
  const std::int64_t deadline = start + static_cast<std::int64_t>(timeout_s * 1e9);
  while (true) {
    bool all = true;
    for (auto& host : buses_) {
      host->Poll();
      all = all && host->SilentBoards().empty();
    }
    const std::int64_t now = rt::MonotonicNanos();
    wait.waited_ns = now - start;
    if (all) return wait;
    if (now >= deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  for (auto& host : buses_) {
    for (int address : host->SilentBoards()) {
      std::string joints;
      for (const JointConfig* j : host->joints()) {
        if (j->board == address) joints += (joints.empty() ? "" : ", ") + j->name;
      }
      wait.silent += fmt::format("{}{} board {} ({})", wait.silent.empty() ? "" : "; ",
                                 host->config().interface, address, joints);
    }
  }
  return wait;
}

hal::ConfigureResult CanRobot::Configure() {
  const double timeout_ms = startup_timeout_s_ * 1e3;
  spdlog::info("can: waiting for {} boards' first broadcast (at most {:.0f} ms)", num_boards(),
               timeout_ms);
  const BoardWait wait = WaitForBoards();
  if (wait.silent.empty()) {
    return {hal::Status::kOk, fmt::format("all {} boards heard after {:.0f} ms", wait.boards,
                                          static_cast<double>(wait.waited_ns) * 1e-6)};
  }
  return {hal::Status::kTimeout,
          fmt::format("no broadcast within {:.0f} ms (robot.options.startup_timeout_s) from {}",
                      timeout_ms, wait.silent)};
}

CanJointGroup* CanRobot::can_group(std::string_view name) const {
  for (CanJointGroup* g : groups_) {
    if (g->name() == name) return g;
  }
  return nullptr;
}

void CheckBuses(const std::vector<BusConfig>& buses, const config::Section& section) {
  for (std::size_t i = 0; i < buses.size(); ++i) {
    try {
      CheckBusLoad(buses[i]);
    } catch (const std::invalid_argument& e) {
      config::Context ctx(section.file, section.key);
      ctx.Push("buses");
      ctx.Push(fmt::format("[{}]", i));
      YAML::Node at = section.node["buses"];
      if (at.IsDefined() && at.IsSequence() && i < at.size()) {
        at = at[i];
        if (at["command_period_s"].IsDefined()) {
          ctx.Push("command_period_s");
          at = at["command_period_s"];
        }
      } else {
        at = section.node;
      }
      ctx.Fail(at, e.what());
    }
  }
}

void RegisterBackends() {
  {
    hal::RobotRegistry::Entry entry;
    entry.name = "can";
    entry.description = "iCub motor boards on SocketCAN interfaces (can0 on the robot, vcan0 "
                        "against `cubreach can serve-boards` / `cubreach sim --can`)";
    entry.create = [](const config::Section& section) -> std::unique_ptr<hal::Robot> {
      const auto options = config::LoadSection<CanBackendOptions>(section);
      CheckBuses(options.buses, section);
      return std::make_unique<CanRobot>(options);
    };
    entry.check = [](const config::Section& section) {
      const auto options = config::LoadSection<CanBackendOptions>(section);
      CheckBuses(options.buses, section);
      return config::ToYaml(options);
    };
    entry.document = [] { return config::DocumentDefaults<CanBackendOptions>(); };
    hal::Robots().Register(std::move(entry));
  }
  {
    hal::RobotRegistry::Entry entry;
    entry.name = "replay";
    entry.description = "a recorded candump log of iCub CAN traffic played back in real time";
    entry.create = [](const config::Section& section) -> std::unique_ptr<hal::Robot> {
      const auto options = config::LoadSection<ReplayBackendOptions>(section);
      CanBackendOptions can;
      can.buses = options.buses;  // no load check: the log is what it is
      const BusFactory factory = [options](const BusConfig& bus) -> std::unique_ptr<socketcan::Bus> {
        socketcan::ReplayOptions r;
        r.log = options.log;
        r.interface = bus.interface;
        r.rate = options.rate;
        r.loop = options.loop;
        return std::make_unique<socketcan::ReplayBus>(r);
      };
      return std::make_unique<CanRobot>(can, factory, HostBusOptions{true}, "replay");
    };
    entry.check = [](const config::Section& section) {
      return config::ToYaml(config::LoadSection<ReplayBackendOptions>(section));
    };
    entry.document = [] { return config::DocumentDefaults<ReplayBackendOptions>(); };
    hal::Robots().Register(std::move(entry));
  }
}

}  // namespace cubreach::icub_can
