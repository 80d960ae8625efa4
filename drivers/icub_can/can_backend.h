#pragma once

/// @file
/// The `can` backend of the HAL: each configured joint group is a CanJointGroup on the
/// HostBus of its CAN bus. Positions and faults come from the boards' broadcasts (never from
/// a blocking read); set-points go out once per command period as SET_COMMAND_POSITION (direct
/// mode), POSITION_MOVE (position mode, when the target changes) or VELOCITY_MOVE. The `replay`
/// backend is the same robot on buses that play a candump log back.

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/icub_can/bus_config.h"
#include "drivers/icub_can/host_bus.h"
#include "hal/joint_group.h"
#include "hal/robot.h"

namespace cubreach::icub_can {

/// A joint group whose joints are axes of iCub boards. Not copyable. Threading as
/// hal::JointGroup: Read/Write*/SetControlMode/Activate/Deactivate from the control loop
/// (real-time safe: no allocation, no lock, no blocking call), Enable/Disable from another
/// thread while the loop is not commanding.
///
/// Lifecycle (hal/lifecycle.h): inactive after the open sequence, active once enabled. A board
/// of the group lost (silent for two silence windows, HostBus::NoteSilence) puts it in error
/// (commands refused: kFault); the CanRobot's recovery configures it again once it is heard,
/// while its joints read kFaultCommunication, and then the group is inactive (commands
/// refused: kNotEnabled) until Activate. In inactive, SetControlMode only records the mode;
/// Activate sends it, with the set-points taken from the measured positions.
class CanJointGroup final : public hal::JointGroup {
 public:
  CanJointGroup(std::string name, const GroupConfig& config, HostBus* bus);

  const std::string& name() const override { return name_; }
  std::span<const std::string> joint_names() const override { return joint_names_; }
  std::span<const hal::JointLimits> limits() const override { return limits_; }
  bool SupportsMode(hal::ControlMode mode) const override;
  hal::Status Read(hal::JointState* state) override;
  hal::Status WritePositions(std::span<const double> positions) override;
  hal::Status WriteVelocities(std::span<const double> velocities) override;
  hal::Status SetReferenceVelocities(std::span<const double> velocities) override;
  hal::Status SetControlMode(hal::ControlMode mode) override;
  hal::ControlMode control_mode() const override { return mode_; }
  /// Sends the current mode to every joint and waits (status_timeout_s) for the boards' STATUS
  /// to confirm it; kTimeout when one does not, kFault when one reports hwFault.
  hal::Status Enable() override;
  /// Idle on every joint, confirmed by STATUS.
  hal::Status Disable() override;
  bool enabled() const override { return enabled_; }
  hal::Lifecycle lifecycle() const override { return lifecycle_; }
  hal::Status Activate() override;
  hal::Status Deactivate() override;

  /// The control-mode byte the joint's board last reported (protocol.h `mode::`).
  std::uint8_t board_mode(std::size_t joint) const { return bus_->axis(*joints_[joint]).mode; }
  const JointConfig& joint_config(std::size_t joint) const { return *joints_[joint]; }
  HostBus& host_bus() { return *bus_; }
  /// Command periods in which frames went out.
  std::uint64_t command_cycles() const { return command_cycles_; }

 private:
  hal::Status Emit(std::int64_t now_ns);
  hal::Status SendModeToAll(hal::ControlMode mode);
  static std::uint8_t ModeByte(hal::ControlMode mode);

  std::string name_;
  HostBus* bus_;
  std::vector<const JointConfig*> joints_;
  std::vector<std::string> joint_names_;
  std::vector<hal::JointLimits> limits_;
  hal::ControlMode mode_{hal::ControlMode::kIdle};
  bool enabled_{false};
  hal::Lifecycle lifecycle_{hal::Lifecycle::kInactive};
  std::vector<double> position_command_;  // [rad]
  std::vector<double> velocity_command_;  // [rad/s]
  std::vector<double> reference_speed_;   // [rad/s]
  std::vector<std::int32_t> last_target_ticks_;
  std::vector<std::int16_t> last_speed_;
  std::vector<bool> target_sent_;
  std::vector<Frame> tx_;  // one cycle's frames, sized at construction
  std::int64_t period_ns_;
  std::int64_t last_emit_ns_{0};
  std::uint64_t command_cycles_{0};
};

/// What CanRobot::WaitForBoards found.
struct BoardWait {
  std::size_t boards{0};      ///< the boards waited for
  std::int64_t waited_ns{0};  ///< until every one was heard, or the bound
  /// The boards not heard within the bound ("vcan0 board 3 (r_elbow, r_wrist_prosup)", "; "
  /// between them); empty when every one was.
  std::string silent;
};

/// Makes the endpoint of one bus (RawSocket on `bus.interface` by default).
using BusFactory = std::function<std::unique_ptr<socketcan::Bus>(const BusConfig& bus)>;
std::unique_ptr<socketcan::Bus> OpenSocketCan(const BusConfig& bus);

/// The robot: one HostBus per configured bus, its groups as CanJointGroups. Construction
/// checks the bus load, opens the sockets and runs the open sequence (it blocks and throws
/// std::runtime_error / std::invalid_argument with what is wrong), then starts the recovery:
/// a thread of its own (`can-recovery`, not real-time) that configures again every board heard
/// after a silence (HostBus::RestoreHeardBoards). It cannot run on the control thread, whose
/// cycle must not wait on the bus, and the backend has no receive thread of its own: the
/// control thread polls. It wakes every 10 ms and sends only for a board that came back.
class CanRobot final : public hal::Robot {
 public:
  explicit CanRobot(const CanBackendOptions& options, const BusFactory& factory = OpenSocketCan,
                    HostBusOptions bus_options = {}, std::string backend = "can");
  ~CanRobot() override;

  /// Flushes the TX queues (the boards run their own loops; nothing to advance).
  void Step(std::int64_t period_ns) override;
  /// The boards of every bus.
  std::size_t num_boards() const;
  /// Outside the loop, just before its first cycle (it blocks): polls every bus until no
  /// board is silent, for at most startup_timeout_s, so that a loop does not start on a board
  /// still coming up, nor on the backlog queued since the open sequence (read oldest first,
  /// it makes a board look silent). The boards still silent after the bound are named.
  BoardWait WaitForBoards();
  double startup_timeout_s() const { return startup_timeout_s_; }
  /// hal::Robot's Configure: WaitForBoards, its bound and outcome logged ("all 9 boards heard
  /// after 4 ms"); kTimeout naming the boards not heard.
  hal::ConfigureResult Configure() override;
  /// Boards configured again by the recovery since construction.
  std::uint64_t boards_restored() const { return boards_restored_.load(); }

  std::size_t num_buses() const { return buses_.size(); }
  HostBus& host_bus(std::size_t i) { return *buses_[i]; }
  CanJointGroup* can_group(std::string_view name) const;

 private:
  void RunRecovery();

  std::vector<std::unique_ptr<HostBus>> buses_;
  std::vector<CanJointGroup*> groups_;
  double startup_timeout_s_;
  std::atomic<std::uint64_t> boards_restored_{0};
  std::atomic<bool> stop_recovery_{false};
  std::thread recovery_;  // last: stopped before the buses go
};

/// Registers "can" and "replay" with hal::Robots(). Options are located in errors by the
/// section they come from; the bus-load check runs in `config check` too.
void RegisterBackends();

/// Checks every bus of `options` (load budget); throws config::ConfigError located at
/// `section` (the backend's options) when one is over.
void CheckBuses(const std::vector<BusConfig>& buses, const config::Section& section);

}  // namespace cubreach::icub_can
