#include "drivers/icub_can/describe.h"

#include <fmt/format.h>

#include "drivers/icub_can/overloaded.h"
#include "drivers/socketcan/error_frame.h"

namespace cubreach::icub_can {

namespace {

std::string At(const AxisAddress& a) { return fmt::format("{}.{}", a.board, a.axis); }

template <Opcode Op>
const char* NameOf() {
  switch (Op) {
    case Opcode::kSetCommandPosition: return "SET_COMMAND_POSITION";
    case Opcode::kSetMinPosition: return "SET_MIN_POSITION";
    case Opcode::kSetMaxPosition: return "SET_MAX_POSITION";
    case Opcode::kSetCurrentLimit: return "SET_CURRENT_LIMIT";
    case Opcode::kSetVelShift: return "SET_VEL_SHIFT";
    case Opcode::kSetVelTimeout: return "SET_VEL_TIMEOUT";
    case Opcode::kSetPGain: return "SET_P_GAIN";
    case Opcode::kSetDGain: return "SET_D_GAIN";
    case Opcode::kSetIGain: return "SET_I_GAIN";
    case Opcode::kSetIlimGain: return "SET_ILIM_GAIN";
    case Opcode::kSetOffset: return "SET_OFFSET";
    case Opcode::kSetScale: return "SET_SCALE";
    case Opcode::kSetTlim: return "SET_TLIM";
    case Opcode::kStopTrajectory: return "STOP_TRAJECTORY";
    case Opcode::kGetEncoderPosition: return "GET_ENCODER_POSITION";
    case Opcode::kGetControlMode: return "GET_CONTROL_MODE";
    default: return "?";
  }
}

}  // namespace

std::string Describe(const Message& message) {
  return std::visit(
      Overloaded{
          [](const std::monostate&) -> std::string { return "(nothing)"; },
          [](const SetControlMode& m) {
            return fmt::format("SET_CONTROL_MODE {} {}", At(m.to), mode::Name(m.mode));
          },
          [](const PositionMove& m) {
            return fmt::format("POSITION_MOVE {} to {} ticks at {} (x10 ticks/s)", At(m.to),
                               m.target_ticks, m.speed);
          },
          [](const VelocityMove& m) {
            return fmt::format("VELOCITY_MOVE {} speed {} acceleration {}", At(m.to), m.speed,
                               m.acceleration);
          },
          [](const SetBcastPolicy& m) {
            return fmt::format("SET_BCAST_POLICY {} mask 0x{:x}", At(m.to), m.mask);
          },
          [](const SetSpeedEstimShift& m) {
            return fmt::format("SET_SPEED_ESTIM_SHIFT {} {} {} {} {}", At(m.to), m.joint_velocity,
                               m.joint_acceleration, m.motor_velocity, m.motor_acceleration);
          },
          [](const SetPosStictionParams& m) {
            return fmt::format("SET_POS_STICTION_PARAMS {} {} {}", At(m.to), m.up, m.down);
          },
          [](const GetFirmwareVersion& m) {
            return fmt::format("GET_FIRMWARE_VERSION {} (host protocol {}.{})", At(m.to),
                               m.host_major, m.host_minor);
          },
          [](const FirmwareVersionReply& m) {
            return fmt::format("firmware {}: board type {}, version {}.{} build {}, protocol {}.{}{}",
                               At(m.from), m.board_type, m.version, m.revision, m.build,
                               m.protocol_major, m.protocol_minor,
                               m.protocol_ok ? "" : " (host's NOT acknowledged)");
          },
          [](const EncoderPositionReply& m) {
            return fmt::format("encoder {}: {} ticks, speed {}", At(m.from), m.position_ticks, m.speed);
          },
          [](const ControlModeReply& m) {
            return fmt::format("control mode {}: {}", At(m.from), mode::Name(m.mode));
          },
          [](const PositionBroadcast& m) {
            return fmt::format("POSITION board {}: {} {}", m.board, m.position_ticks[0],
                               m.position_ticks[1]);
          },
          [](const PidValBroadcast& m) {
            return fmt::format("PID_VAL board {}: {} {}", m.board, m.output[0], m.output[1]);
          },
          [](const StatusBroadcast& m) {
            return fmt::format("STATUS board {}: axis 0 {} flags 0x{:02x}, axis 1 {} flags 0x{:02x}, "
                               "CAN 0x{:02x}, board 0x{:02x}, errors TX {} RX {}",
                               m.board, mode::Name(m.mode[0]), m.fault_flags[0],
                               mode::Name(m.mode[1]), m.fault_flags[1], m.can_status,
                               m.board_status, m.tx_error_count, m.rx_error_count);
          },
          [](const CurrentBroadcast& m) {
            return fmt::format("CURRENT board {}: {} {}", m.board, m.current[0], m.current[1]);
          },
          [](const VelocityBroadcast& m) {
            return fmt::format("VELOCITY board {}: {} {} (acc {} {})", m.board, m.speed[0],
                               m.speed[1], m.acceleration[0], m.acceleration[1]);
          },
          [](const PidErrorBroadcast& m) {
            return fmt::format("PID_ERROR board {}: {} {}", m.board, m.position_error[0],
                               m.position_error[1]);
          },
          [](const AdditionalStatusBroadcast& m) {
            return fmt::format("ADDITIONAL_STATUS board {}: interaction {} {}", m.board,
                               m.interaction_mode[0], m.interaction_mode[1]);
          },
          [](const OverflowBroadcast& m) {
            return fmt::format("OVERFLOW board {}: its CAN buffer was full", m.board);
          },
          [](const BootloaderQuery& m) {
            return fmt::format("bootloader query from {} to {}", m.from,
                               m.to == kBroadcastAddress ? std::string("every board")
                                                         : std::to_string(m.to));
          },
          [](const BootloaderReply& m) {
            return fmt::format("bootloader reply from board {}: type {}, firmware {}.{} build {}",
                               m.from, m.board_type, m.version, m.revision, m.build);
          },
          [](const auto& m) -> std::string {
            using T = std::decay_t<decltype(m)>;
            if constexpr (requires { m.value; }) {
              return fmt::format("{} {} {}", NameOf<T::kOpcode>(), At(m.to), m.value);
            } else {
              return fmt::format("{} {}", NameOf<T::kOpcode>(), At(m.to));
            }
          },
      },
      message);
}

std::string Describe(const Frame& frame) {
  if (frame.error()) {
    return "error frame: " + socketcan::DescribeErrorFrame(socketcan::DecodeErrorFrame(frame));
  }
  const Decoded d = Decode(frame);
  if (!d.ok()) {
    return fmt::format("{}: {}", d.error == DecodeError::kUnsupported ? "other" : "malformed",
                       ToString(d.error));
  }
  return Describe(d.message);
}

}  // namespace cubreach::icub_can
