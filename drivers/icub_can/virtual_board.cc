#include "drivers/icub_can/virtual_board.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "drivers/icub_can/overloaded.h"

namespace cubreach::icub_can {

namespace {

std::int16_t SaturateI16(double v) {
  if (!(v > std::numeric_limits<std::int16_t>::min())) return std::numeric_limits<std::int16_t>::min();
  if (v >= std::numeric_limits<std::int16_t>::max()) return std::numeric_limits<std::int16_t>::max();
  return static_cast<std::int16_t>(std::lround(v));
}
std::int32_t SaturateI32(double v) {
  if (!(v > std::numeric_limits<std::int32_t>::min())) return std::numeric_limits<std::int32_t>::min();
  if (v >= std::numeric_limits<std::int32_t>::max()) return std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(std::lround(v));
}

// rec_pid bits of the firmware (_received_pid[axis].rec_pid); 0x7F = all seven gains received.
constexpr std::uint8_t kPidKp = 0x01, kPidKd = 0x02, kPidKi = 0x04, kPidIlim = 0x08,
                       kPidOffset = 0x10, kPidScale = 0x20, kPidTlim = 0x40, kPidAll = 0x7F;
// SET_CURRENT_LIMIT accepts 0 < v ≤ MAX_CURRENT.
constexpr std::int32_t kMaxCurrent = 25000;

bool PositionModes(std::uint8_t m) {
  return m == mode::kPosition || m == mode::kImpedancePos || m == mode::kMixed;
}
bool VelocityModes(std::uint8_t m) {
  return m == mode::kVelocity || m == mode::kImpedanceVel || m == mode::kMixed;
}
// Modes the emulation can run (helper_controlmode_api_to_fw without torque and open loop,
// which need a force model the HAL does not offer). Others are ignored, as unknown ones are.
bool Runnable(std::uint8_t m) {
  return m == mode::kIdle || m == mode::kPosition || m == mode::kVelocity || m == mode::kDirect ||
         m == mode::kMixed || m == mode::kImpedancePos || m == mode::kImpedanceVel;
}

}  // namespace

VirtualBoard::VirtualBoard(int address, BoardType type, std::array<const JointConfig*, 2> axes,
                           FirmwareIdentity identity)
    : address_(address),
      synchro_steps_(type == BoardType::kBll ? kBllSynchroSteps : kMc4SynchroSteps),
      identity_(identity) {
  for (int i = 0; i < 2; ++i) {
    Axis& a = axes_[i];
    a.joint = axes[i];
    if (a.joint != nullptr) {
      const auto [lo, hi] = LimitTicks(*a.joint);
      a.min_ticks = lo;
      a.max_ticks = hi;
    } else {
      a.min_ticks = std::numeric_limits<std::int32_t>::min();
      a.max_ticks = std::numeric_limits<std::int32_t>::max();
    }
  }
}

bool VirtualBoard::active(int axis) const {
  const std::uint8_t m = axes_[axis].mode;
  return m != mode::kIdle && m != mode::kHwFault;
}

void VirtualBoard::SetFaultFlags(int axis, std::uint8_t flags) {
  Axis& a = axes_[axis];
  a.fault_flags = flags;
  if (flags != 0) {
    a.mode = mode::kHwFault;
    HoldHere(&a);
  }
}

void VirtualBoard::HoldHere(Axis* a) {
  a->desired = a->position;
  a->set_point = SaturateI32(a->position);
  a->desired_vel = 0;
  a->set_vel = 0;
  InitTrajectory(a, a->position, a->position, 1);
}

void VirtualBoard::InitTrajectory(Axis* a, double current, double final_ticks, int speed) {
  if (speed <= 0) return;
  const double v0 = TrajectoryVelocity(*a);  // [ticks/ms], keeps a running move smooth
  a->x0 = current;
  a->xf = final_ticks;
  const double distance = final_ticks - current;
  a->tf = 100.0 * std::abs(distance) / speed;  // control periods of 1 ms
  a->dx0 = v0 * a->tf;
  a->c1 = 10 * distance - 6 * a->dx0;
  a->c2 = 15 * distance - 8 * a->dx0;
  a->c3 = 6 * distance - 3 * a->dx0;
  if (a->tf < 1) {  // abort_trajectory(final)
    a->ended = true;
    a->curtf = 0;
    a->xf = final_ticks;
    a->stepf = 0;
    return;
  }
  a->stepf = 1.0 / a->tf;
  a->curtf = 0;
  a->ended = false;
}

double VirtualBoard::TrajectoryVelocity(const Axis& a) const {
  if (a.ended || a.curtf == 0 || a.curtf >= 1.0 - a.stepf) return 0.0;
  const double t = a.curtf;
  return (a.dx0 + 3 * a.c1 * t * t - 4 * a.c2 * t * t * t + 5 * a.c3 * t * t * t * t) / a.tf;
}

double VirtualBoard::StepTrajectory(Axis* a) {
  if (a->ended) return a->xf;
  if (a->curtf == 0) {
    a->curtf += a->stepf;
    return a->x0;
  }
  if (a->curtf < 1.0 - a->stepf) {
    const double t = a->curtf;
    const double p = a->dx0 * t + t * t * t * a->c1 - t * t * t * t * a->c2 + t * t * t * t * t * a->c3;
    a->curtf += a->stepf;
    return a->x0 + p;
  }
  a->ended = true;
  return a->xf;
}

void VirtualBoard::SetControlModeFw(Axis* a, std::uint8_t api) {
  // control_enable.c set_control_mode().
  const bool force_idle = api == mode::kForceIdle;
  if (!force_idle && !Runnable(api)) return;
  if (a->mode == mode::kIdle) {
    if (api == mode::kIdle || force_idle) return;
    // enable_motor_pwm(): refused into hwFault without the protocol handshake or the PID gains.
    if (!protocol_ack_ || a->pid_received != kPidAll) {
      a->mode = mode::kHwFault;
      HoldHere(a);
      return;
    }
    a->mode = api;
    HoldHere(a);
    return;
  }
  if (a->mode == mode::kHwFault) {
    if (force_idle) {
      a->mode = mode::kIdle;
      HoldHere(a);
    }
    return;
  }
  a->mode = force_idle ? mode::kIdle : api;
  HoldHere(a);
}

void VirtualBoard::Receive(const Frame& frame, FrameSink* out) {
  const Decoded d = Decode(frame);
  if (!d.ok()) return;
  if (const auto* q = std::get_if<BootloaderQuery>(&d.message)) {
    if (q->to != kBroadcastAddress && q->to != address_) return;
    // can_interface.c, bootloader 0xFF: identify, then disable PWM and every broadcast.
    out->Emit(Encode(BootloaderReply{static_cast<std::uint8_t>(address_), q->from,
                                     kBoardType4dc, identity_.version, identity_.revision,
                                     identity_.build}));
    for (Axis& a : axes_) {
      if (a.mode != mode::kHwFault) a.mode = mode::kIdle;
      HoldHere(&a);
    }
    broadcast_mask_ = 0;
    return;
  }
  Handle(d.message, out);
}

void VirtualBoard::Handle(const Message& message, FrameSink* out) {
  auto axis_of = [this](const AxisAddress& to) -> Axis* {
    return to.board == address_ ? &axes_[to.axis] : nullptr;
  };
  auto clip = [](const Axis& a, std::int32_t v) { return std::clamp(v, a.min_ticks, a.max_ticks); };
  std::visit(
      Overloaded{
          [&](const SetControlMode& m) {
            if (Axis* a = axis_of(m.to)) SetControlModeFw(a, m.mode);
          },
          [&](const PositionMove& m) {
            Axis* a = axis_of(m.to);
            if (a == nullptr || !PositionModes(a->mode)) return;
            a->set_point = clip(*a, m.target_ticks);
            const int speed = std::max<int>(1, m.speed);
            a->desired_vel = 0;
            InitTrajectory(a, a->desired, a->set_point, speed);
          },
          [&](const VelocityMove& m) {
            Axis* a = axis_of(m.to);
            if (a == nullptr || !VelocityModes(a->mode)) return;
            a->vel_counter = 0;
            a->set_vel = m.speed;
            a->set_acc = m.acceleration;
          },
          [&](const SetCommandPosition& m) {
            Axis* a = axis_of(m.to);
            if (a == nullptr || a->mode != mode::kDirect) return;
            a->desired = clip(*a, m.value);
            a->ended = true;
            a->xf = a->desired;
          },
          [&](const SetMinPosition& m) {
            if (Axis* a = axis_of(m.to)) a->min_ticks = m.value;
          },
          [&](const SetMaxPosition& m) {
            if (Axis* a = axis_of(m.to)) a->max_ticks = m.value;
          },
          [&](const SetBcastPolicy& m) {
            if (m.to.board == address_) broadcast_mask_ = m.mask;
          },
          [&](const SetCurrentLimit& m) {
            Axis* a = axis_of(m.to);
            if (a != nullptr && m.value > 0 && m.value <= kMaxCurrent) a->current_limit = m.value;
          },
          [&](const SetVelShift& m) {
            Axis* a = axis_of(m.to);
            if (a != nullptr && m.value >= 0 && m.value <= 16) a->vel_shift = m.value;
          },
          [&](const SetVelTimeout& m) {
            Axis* a = axis_of(m.to);
            if (a != nullptr && m.value >= 0) a->vel_timeout_ms = m.value;
          },
          [&](const SetPGain& m) {
            if (Axis* a = axis_of(m.to)) {
              a->kp = m.value;
              a->pid_received |= kPidKp;
            }
          },
          [&](const SetDGain& m) {
            if (Axis* a = axis_of(m.to)) {
              a->kd = m.value;
              a->pid_received |= kPidKd;
            }
          },
          [&](const SetIGain& m) {
            if (Axis* a = axis_of(m.to)) {
              a->ki = m.value;
              a->pid_received |= kPidKi;
            }
          },
          [&](const SetIlimGain& m) {
            if (Axis* a = axis_of(m.to)) {
              a->ilim = m.value;
              a->pid_received |= kPidIlim;
            }
          },
          [&](const SetOffset& m) {
            if (Axis* a = axis_of(m.to)) {
              a->offset = m.value;
              a->pid_received |= kPidOffset;
            }
          },
          [&](const SetScale& m) {
            if (Axis* a = axis_of(m.to)) {
              a->scale = m.value;
              a->pid_received |= kPidScale;
            }
          },
          [&](const SetTlim& m) {
            if (Axis* a = axis_of(m.to)) {
              a->tlim = m.value;
              a->pid_received |= kPidTlim;
            }
          },
          [&](const SetPosStictionParams& m) {
            if (Axis* a = axis_of(m.to)) {
              a->stiction_up = m.up;
              a->stiction_down = m.down;
            }
          },
          [&](const SetSpeedEstimShift& m) {
            // The firmware takes any byte; a shift beyond 15 would overflow its 16-bit maths.
            if (Axis* a = axis_of(m.to)) a->jnt_vel_shift = std::min<std::uint8_t>(m.joint_velocity, 15);
          },
          [&](const StopTrajectory& m) {
            Axis* a = axis_of(m.to);
            if (a == nullptr || !(PositionModes(a->mode) || VelocityModes(a->mode))) return;
            a->set_vel = 0;
            a->set_acc = 0;
            a->desired_vel = 0;
            InitTrajectory(a, a->position, a->position, 1);
            a->desired = a->position;
          },
          [&](const GetFirmwareVersion& m) {
            if (m.to.board != address_) return;
            protocol_ack_ = identity_.protocol_major == m.host_major &&
                            identity_.protocol_minor >= m.host_minor;
            out->Emit(Encode(FirmwareVersionReply{m.to, kBoardType4dc, identity_.version,
                                                  identity_.revision, identity_.build,
                                                  identity_.protocol_major,
                                                  identity_.protocol_minor, protocol_ack_}));
          },
          [&](const GetEncoderPosition& m) {
            Axis* a = axis_of(m.to);
            if (a == nullptr) return;
            const double per_ms = a->speed / 1000.0 * static_cast<double>(1 << a->jnt_vel_shift);
            out->Emit(Encode(EncoderPositionReply{m.to, SaturateI32(a->position), SaturateI16(per_ms)}));
          },
          [&](const GetControlMode& m) {
            if (Axis* a = axis_of(m.to)) out->Emit(Encode(ControlModeReply{m.to, a->mode}));
          },
          [&](const auto&) {},  // broadcasts and replies of other boards, monostate
      },
      message);
}

StatusBroadcast VirtualBoard::Status() const {
  StatusBroadcast s;
  s.board = static_cast<std::uint8_t>(address_);
  for (int i = 0; i < 2; ++i) {
    s.fault_flags[i] = axes_[i].fault_flags;
    s.mode[i] = axes_[i].mode;
  }
  s.can_status = can_status_;
  s.board_status = board_status_;
  // The error counters (bytes 6-7) stay 0: a virtual bus has no bit errors.
  return s;
}

void VirtualBoard::Tick(const std::array<std::int32_t, 2>& measured_ticks,
                        const std::array<double, 2>& measured_ticks_s, FrameSink* out) {
  for (int i = 0; i < 2; ++i) {
    Axis& a = axes_[i];
    a.position = measured_ticks[i];
    a.speed = measured_ticks_s[i];
    if (!active(i)) {
      a.desired = a.position;  // PID off: nothing to track
      continue;
    }
    if (PositionModes(a.mode) && a.mode != mode::kMixed) {
      a.desired = StepTrajectory(&a);
    } else if (VelocityModes(a.mode)) {
      // Velocity timeout: without VELOCITY_MOVE for vel_timeout ms the reference speed drops to 0.
      if (++a.vel_counter > a.vel_timeout_ms) a.set_vel = 0;
      const double scale = static_cast<double>(1 << a.vel_shift);
      const double target = a.set_vel / scale;          // [ticks/ms]
      const double step = std::max(1, static_cast<int>(a.set_acc)) / scale;  // [ticks/ms per ms]
      if (a.desired_vel < target) a.desired_vel = std::min(target, a.desired_vel + step);
      if (a.desired_vel > target) a.desired_vel = std::max(target, a.desired_vel - step);
      if (a.mode == mode::kMixed) a.desired = StepTrajectory(&a);
      a.desired += a.desired_vel;
    }
    a.desired = std::clamp(a.desired, static_cast<double>(a.min_ticks), static_cast<double>(a.max_ticks));
  }
  Broadcast(out);
  ++tick_;
}

void VirtualBoard::Broadcast(FrameSink* out) {
  const auto slot = static_cast<int>(tick_ % static_cast<std::uint64_t>(synchro_steps_));
  const auto enabled = [this](PeriodicType t) { return (broadcast_mask_ & BroadcastBit(t)) != 0; };
  const auto board = static_cast<std::uint8_t>(address_);
  auto pid_output = [](const Axis& a) {
    const double e = a.desired - a.position;
    const double u = a.kp * e / static_cast<double>(1 << std::clamp<int>(a.scale, 0, 15));
    return SaturateI16(std::clamp(u, -static_cast<double>(a.tlim), static_cast<double>(a.tlim)));
  };
  switch (slot) {
    case 0:
      if (enabled(PeriodicType::kPosition)) {
        out->Emit(Encode(PositionBroadcast{
            board, {SaturateI32(axes_[0].position), SaturateI32(axes_[1].position)}}));
      }
      break;
    case 1:
      if (enabled(PeriodicType::kPidVal)) {
        out->Emit(Encode(PidValBroadcast{board, {pid_output(axes_[0]), pid_output(axes_[1])}, {0, 0}}));
      }
      break;
    case 2:
      if (enabled(PeriodicType::kStatus)) {
        const bool forced = tick_ - last_status_tick_ >= static_cast<std::uint64_t>(kBoardStatusPeriodMs);
        StatusBroadcast s = Status();
        const bool changed = !status_sent_ || s.fault_flags != last_status_.fault_flags ||
                             s.mode != last_status_.mode || s.can_status != last_status_.can_status ||
                             s.board_status != last_status_.board_status;
        if (changed || forced) {
          out->Emit(Encode(s));
          last_status_ = s;
          status_sent_ = true;
          last_status_tick_ = tick_;
        }
      }
      break;
    case 3: {
      if (enabled(PeriodicType::kCurrent)) {
        out->Emit(Encode(CurrentBroadcast{
            board, {static_cast<std::int16_t>(pid_output(axes_[0]) / 4),
                    static_cast<std::int16_t>(pid_output(axes_[1]) / 4)}}));
      }
      if (enabled(PeriodicType::kPidError)) {
        out->Emit(Encode(PidErrorBroadcast{board,
                                           {SaturateI16(axes_[0].desired - axes_[0].position),
                                            SaturateI16(axes_[1].desired - axes_[1].position)},
                                           {0, 0}}));
      }
      if (enabled(PeriodicType::kVelocity)) {
        auto speed = [](const Axis& a) {
          return SaturateI16(a.speed / 1000.0 * static_cast<double>(1 << a.jnt_vel_shift));
        };
        out->Emit(Encode(VelocityBroadcast{board, {speed(axes_[0]), speed(axes_[1])}, {0, 0}}));
      }
      if (enabled(PeriodicType::kAdditionalStatus)) {
        out->Emit(Encode(AdditionalStatusBroadcast{board, {axes_[0].interaction, axes_[1].interaction}}));
      }
      break;
    }
    default: break;
  }
}

}  // namespace cubreach::icub_can
