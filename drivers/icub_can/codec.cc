#include "drivers/icub_can/codec.h"

namespace cubreach::icub_can {

namespace mode {
bool IsKnown(std::uint8_t v) {
  return v <= kSpeedCurrent || v == kOpenLoop || v == kCalibration || v == kHwFault ||
         v == kNotConfigured || v == kConfigured || v == kNoRequest || v == kUnknownError;
}
const char* Name(std::uint8_t v) {
  switch (v) {
    case kIdle: return "idle";
    case kPosition: return "position";
    case kVelocity: return "velocity";
    case kTorque: return "torque";
    case kImpedancePos: return "impedance_pos";
    case kImpedanceVel: return "impedance_vel";
    case kCurrent: return "current";
    case kMixed: return "mixed";
    case kDirect: return "direct";
    case kForceIdle: return "forceIdle";
    case kSpeedVoltage: return "speed_voltage";
    case kSpeedCurrent: return "speed_current";
    case kOpenLoop: return "openloop";
    case kCalibration: return "calibration";
    case kHwFault: return "hwFault";
    case kNotConfigured: return "notConfigured";
    case kConfigured: return "configured";
    case kNoRequest: return "no_request";
    case kUnknownError: return "unknownError";
    default: return "unknown";
  }
}
}  // namespace mode

const char* ToString(DecodeError error) {
  switch (error) {
    case DecodeError::kNone: return "ok";
    case DecodeError::kNotStandard: return "not a standard data frame";
    case DecodeError::kBadLength: return "wrong length";
    case DecodeError::kBadAddress: return "impossible address";
    case DecodeError::kBadValue: return "bad field";
    case DecodeError::kUnsupported: return "unsupported message";
  }
  return "?";
}

namespace {

Frame Polling(std::uint8_t from, std::uint8_t to, std::uint8_t axis, Opcode op, std::uint8_t len) {
  Frame f;
  f.id = MakeId(kClassPollingMotorControl, from, to);
  f.len = len;
  f.data[0] = static_cast<std::uint8_t>((axis != 0 ? kAxisBit : 0) | static_cast<std::uint8_t>(op));
  return f;
}
Frame Command(const AxisAddress& to, Opcode op, std::uint8_t len) {
  return Polling(kHostAddress, to.board, to.axis, op, len);
}
Frame Reply(const AxisAddress& from, Opcode op, std::uint8_t len) {
  return Polling(from.board, kHostAddress, from.axis, op, len);
}
Frame Periodic(std::uint8_t board, PeriodicType type, std::uint8_t len) {
  Frame f;
  f.id = MakeId(kClassPeriodicMotorControl, board, static_cast<std::uint8_t>(type));
  f.len = len;
  return f;
}
std::int16_t I16(const Frame& f, int at) { return static_cast<std::int16_t>(GetU16(f, at)); }
std::int32_t I32(const Frame& f, int at) { return static_cast<std::int32_t>(GetU32(f, at)); }
void PutI16(Frame* f, int at, std::int16_t v) { PutU16(f, at, static_cast<std::uint16_t>(v)); }
void PutI32(Frame* f, int at, std::int32_t v) { PutU32(f, at, static_cast<std::uint32_t>(v)); }

bool IsBoard(std::uint8_t address) {
  return address >= kMinBoardAddress && address <= kMaxBoardAddress;
}

template <typename T>
Decoded Ok(T message) {
  Decoded d;
  d.message = message;
  return d;
}
Decoded Error(DecodeError e) {
  Decoded d;
  d.error = e;
  return d;
}

Decoded DecodeCommand(const Frame& f, AxisAddress to, Opcode op) {
  auto need = [&f](std::uint8_t len) { return f.len == len; };
  switch (op) {
    case Opcode::kSetControlMode:
      if (!need(2)) break;
      return Ok(SetControlMode{to, f.data[1]});
    case Opcode::kPositionMove:
      if (!need(7)) break;
      return Ok(PositionMove{to, I32(f, 1), I16(f, 5)});
    case Opcode::kVelocityMove:
      if (!need(5)) break;
      return Ok(VelocityMove{to, I16(f, 1), I16(f, 3)});
    case Opcode::kSetCommandPosition:
      if (!need(5)) break;
      return Ok(SetCommandPosition{to, I32(f, 1)});
    case Opcode::kSetMinPosition:
      if (!need(5)) break;
      return Ok(SetMinPosition{to, I32(f, 1)});
    case Opcode::kSetMaxPosition:
      if (!need(5)) break;
      return Ok(SetMaxPosition{to, I32(f, 1)});
    case Opcode::kSetCurrentLimit:
      if (!need(5)) break;
      return Ok(SetCurrentLimit{to, I32(f, 1)});
    case Opcode::kSetBcastPolicy:
      if (!need(5)) break;
      return Ok(SetBcastPolicy{to, GetU32(f, 1)});
    case Opcode::kSetVelShift:
      if (!need(3)) break;
      return Ok(SetVelShift{to, I16(f, 1)});
    case Opcode::kSetVelTimeout:
      if (!need(3)) break;
      return Ok(SetVelTimeout{to, I16(f, 1)});
    case Opcode::kSetPGain:
      if (!need(3)) break;
      return Ok(SetPGain{to, I16(f, 1)});
    case Opcode::kSetDGain:
      if (!need(3)) break;
      return Ok(SetDGain{to, I16(f, 1)});
    case Opcode::kSetIGain:
      if (!need(3)) break;
      return Ok(SetIGain{to, I16(f, 1)});
    case Opcode::kSetIlimGain:
      if (!need(3)) break;
      return Ok(SetIlimGain{to, I16(f, 1)});
    case Opcode::kSetOffset:
      if (!need(3)) break;
      return Ok(SetOffset{to, I16(f, 1)});
    case Opcode::kSetScale:
      if (!need(3)) break;
      return Ok(SetScale{to, I16(f, 1)});
    case Opcode::kSetTlim:
      if (!need(3)) break;
      return Ok(SetTlim{to, I16(f, 1)});
    case Opcode::kSetPosStictionParams:
      if (!need(5)) break;
      return Ok(SetPosStictionParams{to, I16(f, 1), I16(f, 3)});
    case Opcode::kSetSpeedEstimShift:
      if (!need(5)) break;
      return Ok(SetSpeedEstimShift{to, f.data[1], f.data[2], f.data[3], f.data[4]});
    case Opcode::kStopTrajectory:
      if (!need(1)) break;
      return Ok(StopTrajectory{to});
    case Opcode::kGetFirmwareVersion:
      if (!need(3)) break;
      return Ok(GetFirmwareVersion{to, f.data[1], f.data[2]});
    case Opcode::kGetEncoderPosition:
      if (!need(1)) break;
      return Ok(GetEncoderPosition{to});
    case Opcode::kGetControlMode:
      if (!need(1)) break;
      return Ok(GetControlMode{to});
    default: return Error(DecodeError::kUnsupported);
  }
  return Error(DecodeError::kBadLength);
}

Decoded DecodeReply(const Frame& f, AxisAddress from, Opcode op) {
  switch (op) {
    case Opcode::kGetFirmwareVersion:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      if (f.data[7] > 1) return Error(DecodeError::kBadValue);
      return Ok(FirmwareVersionReply{from, f.data[1], f.data[2], f.data[3], f.data[4], f.data[5],
                                     f.data[6], f.data[7] == 1});
    case Opcode::kGetEncoderPosition:
      if (f.len != 7) return Error(DecodeError::kBadLength);
      return Ok(EncoderPositionReply{from, I32(f, 1), I16(f, 5)});
    case Opcode::kGetControlMode:
      if (f.len != 3) return Error(DecodeError::kBadLength);
      return Ok(ControlModeReply{from, f.data[1]});
    default: return Error(DecodeError::kUnsupported);
  }
}

Decoded DecodePeriodic(const Frame& f, std::uint8_t board, std::uint8_t type) {
  if (!IsBoard(board)) return Error(DecodeError::kBadAddress);
  switch (static_cast<PeriodicType>(type)) {
    case PeriodicType::kPosition:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(PositionBroadcast{board, {I32(f, 0), I32(f, 4)}});
    case PeriodicType::kPidVal:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(PidValBroadcast{board, {I16(f, 0), I16(f, 2)}, {I16(f, 4), I16(f, 6)}});
    case PeriodicType::kStatus:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(StatusBroadcast{board, {f.data[0], f.data[2]}, {f.data[1], f.data[3]}, f.data[4],
                                f.data[5], f.data[6], f.data[7]});
    case PeriodicType::kCurrent:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(CurrentBroadcast{board, {I16(f, 0), I16(f, 2)}});
    case PeriodicType::kVelocity:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(VelocityBroadcast{board, {I16(f, 0), I16(f, 2)}, {I16(f, 4), I16(f, 6)}});
    case PeriodicType::kPidError:
      if (f.len != 8) return Error(DecodeError::kBadLength);
      return Ok(PidErrorBroadcast{board, {I16(f, 0), I16(f, 2)}, {I16(f, 4), I16(f, 6)}});
    case PeriodicType::kAdditionalStatus:
      if (f.len != 1) return Error(DecodeError::kBadLength);
      return Ok(AdditionalStatusBroadcast{
          board,
          {static_cast<std::uint8_t>(f.data[0] & 0x0F), static_cast<std::uint8_t>(f.data[0] >> 4)}});
    case PeriodicType::kOverflow: return Ok(OverflowBroadcast{board});
    default: return Error(DecodeError::kUnsupported);
  }
}

Decoded DecodeBootloader(const Frame& f, std::uint8_t source, std::uint8_t destination) {
  if (f.len == 0) return Error(DecodeError::kBadLength);
  if (f.data[0] != kBootloaderBroadcast) return Error(DecodeError::kUnsupported);
  if (source == kHostAddress) {
    if (destination == kHostAddress) return Error(DecodeError::kBadAddress);
    if (f.len != 1) return Error(DecodeError::kBadLength);
    return Ok(BootloaderQuery{source, destination});
  }
  if (!IsBoard(source)) return Error(DecodeError::kBadAddress);
  if (f.len != 5) return Error(DecodeError::kBadLength);
  return Ok(BootloaderReply{source, destination, f.data[1], f.data[2], f.data[3], f.data[4]});
}

}  // namespace

Decoded Decode(const Frame& f) {
  if ((f.id & (socketcan::kExtendedFlag | socketcan::kRemoteFlag | socketcan::kErrorFlag)) != 0 ||
      f.id > socketcan::kStandardIdMask) {
    return Error(DecodeError::kNotStandard);
  }
  if (f.len > socketcan::kMaxDataLength) return Error(DecodeError::kBadLength);
  const std::uint8_t cls = IdClass(f.id);
  const std::uint8_t source = IdSource(f.id);
  const std::uint8_t low = IdLow(f.id);
  switch (cls) {
    case kClassPollingMotorControl: {
      if (f.len == 0) return Error(DecodeError::kBadLength);
      const std::uint8_t axis = (f.data[0] & kAxisBit) != 0 ? 1 : 0;
      const auto op = static_cast<Opcode>(f.data[0] & kOpcodeMask);
      if (source == kHostAddress) {
        if (!IsBoard(low)) return Error(DecodeError::kBadAddress);
        return DecodeCommand(f, AxisAddress{low, axis}, op);
      }
      if (low != kHostAddress || !IsBoard(source)) return Error(DecodeError::kBadAddress);
      return DecodeReply(f, AxisAddress{source, axis}, op);
    }
    case kClassPeriodicMotorControl: return DecodePeriodic(f, source, low);
    case kClassBootloader: return DecodeBootloader(f, source, low);
    default: return Error(DecodeError::kUnsupported);
  }
}

template <Opcode Op>
Frame Encode(const Int32Command<Op>& m) {
  Frame f = Command(m.to, Op, 5);
  PutI32(&f, 1, m.value);
  return f;
}
template <Opcode Op>
Frame Encode(const Int16Command<Op>& m) {
  Frame f = Command(m.to, Op, 3);
  PutI16(&f, 1, m.value);
  return f;
}
template <Opcode Op>
Frame Encode(const EmptyCommand<Op>& m) {
  return Command(m.to, Op, 1);
}
template Frame Encode(const SetCommandPosition&);
template Frame Encode(const SetMinPosition&);
template Frame Encode(const SetMaxPosition&);
template Frame Encode(const SetCurrentLimit&);
template Frame Encode(const SetVelShift&);
template Frame Encode(const SetVelTimeout&);
template Frame Encode(const SetPGain&);
template Frame Encode(const SetDGain&);
template Frame Encode(const SetIGain&);
template Frame Encode(const SetIlimGain&);
template Frame Encode(const SetOffset&);
template Frame Encode(const SetScale&);
template Frame Encode(const SetTlim&);
template Frame Encode(const StopTrajectory&);
template Frame Encode(const GetEncoderPosition&);
template Frame Encode(const GetControlMode&);

Frame Encode(const SetControlMode& m) {
  Frame f = Command(m.to, Opcode::kSetControlMode, 2);
  f.data[1] = m.mode;
  return f;
}
Frame Encode(const PositionMove& m) {
  Frame f = Command(m.to, Opcode::kPositionMove, 7);
  PutI32(&f, 1, m.target_ticks);
  PutI16(&f, 5, m.speed);
  return f;
}
Frame Encode(const VelocityMove& m) {
  Frame f = Command(m.to, Opcode::kVelocityMove, 5);
  PutI16(&f, 1, m.speed);
  PutI16(&f, 3, m.acceleration);
  return f;
}
Frame Encode(const SetBcastPolicy& m) {
  Frame f = Command(m.to, Opcode::kSetBcastPolicy, 5);
  PutU32(&f, 1, m.mask);
  return f;
}
Frame Encode(const SetSpeedEstimShift& m) {
  Frame f = Command(m.to, Opcode::kSetSpeedEstimShift, 5);
  f.data[1] = m.joint_velocity;
  f.data[2] = m.joint_acceleration;
  f.data[3] = m.motor_velocity;
  f.data[4] = m.motor_acceleration;
  return f;
}
Frame Encode(const SetPosStictionParams& m) {
  Frame f = Command(m.to, Opcode::kSetPosStictionParams, 5);
  PutI16(&f, 1, m.up);
  PutI16(&f, 3, m.down);
  return f;
}
Frame Encode(const GetFirmwareVersion& m) {
  Frame f = Command(m.to, Opcode::kGetFirmwareVersion, 3);
  f.data[1] = m.host_major;
  f.data[2] = m.host_minor;
  return f;
}
Frame Encode(const FirmwareVersionReply& m) {
  Frame f = Reply(m.from, Opcode::kGetFirmwareVersion, 8);
  f.data[1] = m.board_type;
  f.data[2] = m.version;
  f.data[3] = m.revision;
  f.data[4] = m.build;
  f.data[5] = m.protocol_major;
  f.data[6] = m.protocol_minor;
  f.data[7] = m.protocol_ok ? 1 : 0;
  return f;
}
Frame Encode(const EncoderPositionReply& m) {
  Frame f = Reply(m.from, Opcode::kGetEncoderPosition, 7);
  PutI32(&f, 1, m.position_ticks);
  PutI16(&f, 5, m.speed);
  return f;
}
Frame Encode(const ControlModeReply& m) {
  Frame f = Reply(m.from, Opcode::kGetControlMode, 3);
  f.data[1] = m.mode;
  f.data[2] = 0;
  return f;
}
Frame Encode(const PositionBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kPosition, 8);
  PutI32(&f, 0, m.position_ticks[0]);
  PutI32(&f, 4, m.position_ticks[1]);
  return f;
}
Frame Encode(const PidValBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kPidVal, 8);
  PutI16(&f, 0, m.output[0]);
  PutI16(&f, 2, m.output[1]);
  PutI16(&f, 4, m.duty[0]);
  PutI16(&f, 6, m.duty[1]);
  return f;
}
Frame Encode(const StatusBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kStatus, 8);
  f.data = {m.fault_flags[0], m.mode[0],         m.fault_flags[1],   m.mode[1],
            m.can_status,     m.board_status,    m.tx_error_count,   m.rx_error_count};
  return f;
}
Frame Encode(const CurrentBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kCurrent, 8);
  PutI16(&f, 0, m.current[0]);
  PutI16(&f, 2, m.current[1]);
  return f;
}
Frame Encode(const VelocityBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kVelocity, 8);
  PutI16(&f, 0, m.speed[0]);
  PutI16(&f, 2, m.speed[1]);
  PutI16(&f, 4, m.acceleration[0]);
  PutI16(&f, 6, m.acceleration[1]);
  return f;
}
Frame Encode(const PidErrorBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kPidError, 8);
  PutI16(&f, 0, m.position_error[0]);
  PutI16(&f, 2, m.position_error[1]);
  PutI16(&f, 4, m.torque_error[0]);
  PutI16(&f, 6, m.torque_error[1]);
  return f;
}
Frame Encode(const AdditionalStatusBroadcast& m) {
  Frame f = Periodic(m.board, PeriodicType::kAdditionalStatus, 1);
  f.data[0] = static_cast<std::uint8_t>((m.interaction_mode[0] & 0x0F) |
                                        ((m.interaction_mode[1] & 0x0F) << 4));
  return f;
}
Frame Encode(const OverflowBroadcast& m) { return Periodic(m.board, PeriodicType::kOverflow, 0); }
Frame Encode(const BootloaderQuery& m) {
  Frame f;
  f.id = MakeId(kClassBootloader, m.from, m.to);
  f.len = 1;
  f.data[0] = kBootloaderBroadcast;
  return f;
}
Frame Encode(const BootloaderReply& m) {
  Frame f;
  f.id = MakeId(kClassBootloader, m.from, m.to);
  f.len = 5;
  f.data[0] = kBootloaderBroadcast;
  f.data[1] = m.board_type;
  f.data[2] = m.version;
  f.data[3] = m.revision;
  f.data[4] = m.build;
  return f;
}

Frame Encode(const Message& m) {
  return std::visit(
      [](const auto& message) -> Frame {
        if constexpr (std::is_same_v<std::decay_t<decltype(message)>, std::monostate>) {
          return Frame{};
        } else {
          return Encode(message);
        }
      },
      m);
}

}  // namespace cubreach::icub_can
