#pragma once

/// @file
/// The firmware of one iCub motor-board address (two axes), emulated: it answers the polling
/// commands, obeys the control modes and the position limits as the DSP56F807 firmware does
/// (icub-firmware motorControllerDsp56f807: messages.h, control_enable.c, trajectory.c), runs
/// the minimum-jerk trajectory generator of POSITION_MOVE, and sends its broadcasts in the
/// firmware's slots (POSITION in slot 0 every CAN_SYNCHRO_STEPS ms, PID_VAL in 1, STATUS in 2
/// on change and every 5 s, the others in 3). Pure logic, no I/O: the BoardServer feeds it
/// frames and measured positions and sends what it emits; what it drives (a hal::JointGroup
/// of a simulator or the fake) it only knows through ticks.

#include <array>
#include <cstdint>
#include <vector>

#include "drivers/icub_can/bus_config.h"
#include "drivers/icub_can/codec.h"

namespace cubreach::icub_can {

/// Where the board puts the frames it emits (replies and broadcasts).
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void Emit(const Frame& frame) = 0;
};

/// Firmware identity reported by GET_FIRMWARE_VERSION and the bootloader.
struct FirmwareIdentity {
  std::uint8_t version{1};
  std::uint8_t revision{0x57};
  std::uint8_t build{42};
  std::uint8_t protocol_major{kProtocolMajor};
  std::uint8_t protocol_minor{kProtocolMinor};
};

/// One board address. Copyable (plain state). Single-threaded.
class VirtualBoard {
 public:
  /// `axes[i]` is the joint on axis i, or nullptr when nothing is connected there (the axis
  /// still answers, at position 0). Initial limits are the joints' own (as flashed).
  VirtualBoard(int address, BoardType type, std::array<const JointConfig*, 2> axes,
               FirmwareIdentity identity = {});

  int address() const { return address_; }
  /// Processes one frame seen on the bus (frames for other addresses are ignored).
  void Receive(const Frame& frame, FrameSink* out);
  /// One 1 ms control-loop tick: `measured` are the axes' positions [ticks] and speeds
  /// [ticks/s]; afterwards desired()/active() say what to drive. Broadcasts go to `out`.
  void Tick(const std::array<std::int32_t, 2>& measured_ticks,
            const std::array<double, 2>& measured_ticks_s, FrameSink* out);

  /// True when the axis' amplifier is on (a mode other than idle/hwFault).
  bool active(int axis) const;
  /// The set-point the axis' PID tracks [ticks] (trajectory output, direct command, …).
  double desired(int axis) const { return axes_[axis].desired; }
  std::uint8_t mode(int axis) const { return axes_[axis].mode; }
  std::uint32_t broadcast_mask() const { return broadcast_mask_; }
  bool protocol_acknowledged() const { return protocol_ack_; }
  std::pair<std::int32_t, std::int32_t> limits(int axis) const {
    return {axes_[axis].min_ticks, axes_[axis].max_ticks};
  }

  /// Fault injection: raises (or clears, with 0) STATUS fault flags. A raised flag switches the
  /// amplifier off (mode hwFault) until the host sends forceIdle, as on the MC4.
  void SetFaultFlags(int axis, std::uint8_t flags);
  /// Fault injection: the board's CAN status byte (e.g. can_status::kBusOff).
  void SetCanStatus(std::uint8_t status) { can_status_ = status; }

 private:
  struct Axis {
    const JointConfig* joint{nullptr};
    std::uint8_t mode{mode::kIdle};
    std::int32_t min_ticks{0};
    std::int32_t max_ticks{0};
    double position{0};  // last measured [ticks]
    double speed{0};     // last measured [ticks/s]
    double desired{0};   // PID set-point [ticks]
    std::int32_t set_point{0};
    // Minimum-jerk trajectory (trajectory.c): times in control periods (ms).
    double x0{0}, xf{0}, dx0{0}, tf{0}, curtf{0}, stepf{0}, c1{0}, c2{0}, c3{0};
    bool ended{true};
    // Velocity mode.
    std::int16_t set_vel{0};
    std::int16_t set_acc{0};
    double desired_vel{0};  // [ticks/ms]
    int vel_counter{0};
    int vel_timeout_ms{100};
    int vel_shift{8};
    std::uint8_t jnt_vel_shift{5};
    // PID.
    std::uint8_t pid_received{0};  // bits: kp kd ki ilim offset scale tlim
    std::int16_t kp{0}, kd{0}, ki{0}, ilim{0}, offset{0}, scale{0}, tlim{0};
    std::int16_t stiction_up{0}, stiction_down{0};
    std::int32_t current_limit{0};
    std::uint8_t fault_flags{0};
    std::uint8_t interaction{0};
  };

  void Handle(const Message& m, FrameSink* out);
  void SetControlModeFw(Axis* a, std::uint8_t api_mode);
  void HoldHere(Axis* a);
  void InitTrajectory(Axis* a, double current, double final_ticks, int speed);
  double StepTrajectory(Axis* a);
  double TrajectoryVelocity(const Axis& a) const;
  void Broadcast(FrameSink* out);
  StatusBroadcast Status() const;

  int address_;
  int synchro_steps_;
  FirmwareIdentity identity_;
  std::array<Axis, 2> axes_{};
  std::uint32_t broadcast_mask_{0};  // the firmware's broadcast_mask[] for this address pair
  bool protocol_ack_{false};
  std::uint8_t can_status_{0};
  std::uint8_t board_status_{0};
  std::uint64_t tick_{0};
  std::uint64_t last_status_tick_{0};
  bool status_sent_{false};
  StatusBroadcast last_status_{};
};

}  // namespace cubreach::icub_can
