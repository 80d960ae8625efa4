#pragma once

/// @file
/// The iCub CAN protocol as typed messages, with a pure encoder and decoder (no I/O, no
/// allocation, no exceptions: real-time safe). Byte layouts are those of the protocol
/// reference: data[0] = axis bit | opcode for polling frames, little-endian fields after it;
/// periodic frames carry both axes of one address.
///
/// Directions: a *command* goes from the host (address 0) to a board (1..14) in class 0; a
/// *reply* comes back in class 0 with source = board, destination = 0 and data[0] unchanged;
/// a *broadcast* is a class-1 frame whose low nibble is the message type.

#include <array>
#include <cstdint>
#include <variant>

#include "drivers/icub_can/protocol.h"
#include "drivers/socketcan/frame.h"

namespace cubreach::icub_can {

using socketcan::Frame;

/// One axis of a board address (a 4DC board answers on two consecutive addresses, so every
/// address carries axes 0 and 1).
struct AxisAddress {
  std::uint8_t board{1};  ///< 1..14
  std::uint8_t axis{0};   ///< 0 or 1
  bool operator==(const AxisAddress&) const = default;
};

// ---- Commands (host → board). ----------------------------------------------------------------

/// A command whose payload is one little-endian int32 at data[1..4] (DLC 5).
template <Opcode Op>
struct Int32Command {
  static constexpr Opcode kOpcode = Op;
  AxisAddress to{};
  std::int32_t value{0};
  bool operator==(const Int32Command&) const = default;
};
/// A command whose payload is one little-endian int16 at data[1..2] (DLC 3).
template <Opcode Op>
struct Int16Command {
  static constexpr Opcode kOpcode = Op;
  AxisAddress to{};
  std::int16_t value{0};
  bool operator==(const Int16Command&) const = default;
};
/// A command without payload (DLC 1).
template <Opcode Op>
struct EmptyCommand {
  static constexpr Opcode kOpcode = Op;
  AxisAddress to{};
  bool operator==(const EmptyCommand&) const = default;
};

using SetCommandPosition = Int32Command<Opcode::kSetCommandPosition>;  ///< ticks, direct mode
using SetMinPosition = Int32Command<Opcode::kSetMinPosition>;          ///< ticks
using SetMaxPosition = Int32Command<Opcode::kSetMaxPosition>;          ///< ticks
using SetCurrentLimit = Int32Command<Opcode::kSetCurrentLimit>;        ///< board current units
using SetVelShift = Int16Command<Opcode::kSetVelShift>;                ///< velocity shift, 0..16
using SetVelTimeout =
    Int16Command<Opcode::kSetVelTimeout>;  ///< [ms] without VELOCITY_MOVE before stopping
using SetPGain = Int16Command<Opcode::kSetPGain>;
using SetDGain = Int16Command<Opcode::kSetDGain>;
using SetIGain = Int16Command<Opcode::kSetIGain>;
using SetIlimGain = Int16Command<Opcode::kSetIlimGain>;
using SetOffset = Int16Command<Opcode::kSetOffset>;
using SetScale = Int16Command<Opcode::kSetScale>;
using SetTlim = Int16Command<Opcode::kSetTlim>;
using StopTrajectory = EmptyCommand<Opcode::kStopTrajectory>;
using GetEncoderPosition = EmptyCommand<Opcode::kGetEncoderPosition>;
using GetControlMode = EmptyCommand<Opcode::kGetControlMode>;

/// SET_CONTROL_MODE, DLC 2: data[1] = mode byte (protocol.h `mode::`).
struct SetControlMode {
  AxisAddress to{};
  std::uint8_t mode{mode::kIdle};
  bool operator==(const SetControlMode&) const = default;
};
/// POSITION_MOVE, DLC 7: int32 target [ticks] at 1..4, int16 reference speed at 5..6 in the
/// firmware's unit of 10 ticks/s (its trajectory lasts 100·|Δ|/speed ms).
struct PositionMove {
  AxisAddress to{};
  std::int32_t target_ticks{0};
  std::int16_t speed{0};
  bool operator==(const PositionMove&) const = default;
};
/// VELOCITY_MOVE, DLC 5: int16 speed at 1..2 (2^velShift · ticks/ms), int16 acceleration at 3..4.
struct VelocityMove {
  AxisAddress to{};
  std::int16_t speed{0};
  std::int16_t acceleration{0};
  bool operator==(const VelocityMove&) const = default;
};
/// SET_BCAST_POLICY, DLC 5: uint32 mask at 1..4, bit (type − 1) enables periodic `type`.
struct SetBcastPolicy {
  AxisAddress to{};
  std::uint32_t mask{0};
  bool operator==(const SetBcastPolicy&) const = default;
};
/// SET_SPEED_ESTIM_SHIFT, DLC 5: four uint8 shifts.
struct SetSpeedEstimShift {
  AxisAddress to{};
  std::uint8_t joint_velocity{0};
  std::uint8_t joint_acceleration{0};
  std::uint8_t motor_velocity{0};
  std::uint8_t motor_acceleration{0};
  bool operator==(const SetSpeedEstimShift&) const = default;
};
/// SET_POS_STICTION_PARAMS, DLC 5: int16 up at 1..2, int16 down at 3..4.
struct SetPosStictionParams {
  AxisAddress to{};
  std::int16_t up{0};
  std::int16_t down{0};
  bool operator==(const SetPosStictionParams&) const = default;
};
/// GET_FIRMWARE_VERSION request, DLC 3: the host's protocol version at 1 (major) and 2
/// (minor); the board acknowledges when its major is equal and its minor not older.
struct GetFirmwareVersion {
  AxisAddress to{};
  std::uint8_t host_major{kProtocolMajor};
  std::uint8_t host_minor{kProtocolMinor};
  bool operator==(const GetFirmwareVersion&) const = default;
};

// ---- Replies (board → host). -----------------------------------------------------------------

/// GET_FIRMWARE_VERSION reply, DLC 8 (MC4 firmware messages.h): [1] board type, [2] firmware
/// version, [3] revision, [4] build, [5] protocol major, [6] protocol minor, [7] acknowledged.
struct FirmwareVersionReply {
  AxisAddress from{};
  std::uint8_t board_type{kBoardType4dc};
  std::uint8_t version{0};
  std::uint8_t revision{0};
  std::uint8_t build{0};
  std::uint8_t protocol_major{kProtocolMajor};
  std::uint8_t protocol_minor{kProtocolMinor};
  bool protocol_ok{false};
  bool operator==(const FirmwareVersionReply&) const = default;
};
/// GET_ENCODER_POSITION reply, DLC 7: int32 position [ticks] at 1..4, int16 speed at 5..6.
struct EncoderPositionReply {
  AxisAddress from{};
  std::int32_t position_ticks{0};
  std::int16_t speed{0};
  bool operator==(const EncoderPositionReply&) const = default;
};
/// GET_CONTROL_MODE reply, DLC 3: mode byte at 1, 0 at 2.
struct ControlModeReply {
  AxisAddress from{};
  std::uint8_t mode{mode::kIdle};
  bool operator==(const ControlModeReply&) const = default;
};

// ---- Periodic broadcasts (board, class 1), both axes per frame, DLC 8 unless noted. -----------

struct PositionBroadcast {  ///< int32 ticks, axis 0 at 0..3, axis 1 at 4..7
  std::uint8_t board{1};
  std::array<std::int32_t, 2> position_ticks{};
  bool operator==(const PositionBroadcast&) const = default;
};
struct PidValBroadcast {  ///< int16 PID output at 0..1 / 2..3, int16 duty cycle at 4..5 / 6..7
  std::uint8_t board{1};
  std::array<std::int16_t, 2> output{};
  std::array<std::int16_t, 2> duty{};
  bool operator==(const PidValBroadcast&) const = default;
};
struct StatusBroadcast {  ///< fault flags and mode per axis, CAN and board status, error counters
  std::uint8_t board{1};
  std::array<std::uint8_t, 2> fault_flags{};  ///< axis_fault:: bits
  std::array<std::uint8_t, 2> mode{};         ///< mode:: bytes
  std::uint8_t can_status{0};                 ///< can_status:: bits
  std::uint8_t board_status{0};               ///< board_status:: bits
  std::uint8_t tx_error_count{0};
  std::uint8_t rx_error_count{0};
  bool operator==(const StatusBroadcast&) const = default;
};
struct CurrentBroadcast {  ///< int16 per axis at 0..1 / 2..3, bytes 4..7 zero
  std::uint8_t board{1};
  std::array<std::int16_t, 2> current{};
  bool operator==(const CurrentBroadcast&) const = default;
};
struct VelocityBroadcast {  ///< int16 speed 0..1 / 2..3, int16 acceleration 4..5 / 6..7
  std::uint8_t board{1};
  std::array<std::int16_t, 2> speed{};
  std::array<std::int16_t, 2> acceleration{};
  bool operator==(const VelocityBroadcast&) const = default;
};
struct PidErrorBroadcast {  ///< int16 position error 0..1 / 2..3, torque error 4..5 / 6..7
  std::uint8_t board{1};
  std::array<std::int16_t, 2> position_error{};
  std::array<std::int16_t, 2> torque_error{};
  bool operator==(const PidErrorBroadcast&) const = default;
};
struct AdditionalStatusBroadcast {  ///< DLC 1: interaction mode, axis 0 low nibble, axis 1 high
  std::uint8_t board{1};
  std::array<std::uint8_t, 2> interaction_mode{};
  bool operator==(const AdditionalStatusBroadcast&) const = default;
};
struct OverflowBroadcast {  ///< the board's CAN buffer overflowed (any DLC)
  std::uint8_t board{1};
  bool operator==(const OverflowBroadcast&) const = default;
};

// ---- Bootloader (class 7). -------------------------------------------------------------------

/// data[0] = 0xFF sent to 0xF (every board) or one address: "who are you". On MC4 firmware it
/// also disables the amplifiers and clears the broadcast masks.
struct BootloaderQuery {
  std::uint8_t from{kHostAddress};
  std::uint8_t to{kBroadcastAddress};
  bool operator==(const BootloaderQuery&) const = default;
};
/// The answer, DLC 5: [0xFF, board type, firmware version, revision, build].
struct BootloaderReply {
  std::uint8_t from{1};
  std::uint8_t to{kHostAddress};
  std::uint8_t board_type{kBoardType4dc};
  std::uint8_t version{0};
  std::uint8_t revision{0};
  std::uint8_t build{0};
  bool operator==(const BootloaderReply&) const = default;
};

/// Every message the codec knows; std::monostate when a frame did not decode.
using Message =
    std::variant<std::monostate, SetControlMode, PositionMove, VelocityMove, SetCommandPosition,
                 SetMinPosition, SetMaxPosition, SetBcastPolicy, SetCurrentLimit, SetVelShift,
                 SetVelTimeout, SetPGain, SetDGain, SetIGain, SetIlimGain, SetOffset, SetScale,
                 SetTlim, SetPosStictionParams, SetSpeedEstimShift, StopTrajectory,
                 GetFirmwareVersion, GetEncoderPosition, GetControlMode, FirmwareVersionReply,
                 EncoderPositionReply, ControlModeReply, PositionBroadcast, PidValBroadcast,
                 StatusBroadcast, CurrentBroadcast, VelocityBroadcast, PidErrorBroadcast,
                 AdditionalStatusBroadcast, OverflowBroadcast, BootloaderQuery, BootloaderReply>;

/// Why a frame did not decode.
enum class DecodeError : std::uint8_t {
  kNone,
  kNotStandard,  ///< extended, remote or error frame: not iCub protocol traffic
  kBadLength,    ///< the DLC is not the one the message requires (corrupt or truncated)
  kBadAddress,   ///< impossible source/destination (e.g. board to board, address 0 or 15)
  kBadValue,     ///< a field out of range (e.g. an axis flag on a non-axis message)
  kUnsupported,  ///< well-formed traffic cubreach does not use (other opcodes, sensor classes)
};
const char* ToString(DecodeError error);

struct Decoded {
  Message message{};
  DecodeError error{DecodeError::kNone};
  bool ok() const { return error == DecodeError::kNone; }
};

/// Decodes one frame. Never throws, never allocates; any id, length and payload is accepted
/// (a DLC above 8 is treated as malformed).
Decoded Decode(const Frame& frame);

// ---- Encoders: one per message type, DLC and bytes as documented above. -----------------------

template <Opcode Op>
Frame Encode(const Int32Command<Op>& m);
template <Opcode Op>
Frame Encode(const Int16Command<Op>& m);
template <Opcode Op>
Frame Encode(const EmptyCommand<Op>& m);
Frame Encode(const SetControlMode& m);
Frame Encode(const PositionMove& m);
Frame Encode(const VelocityMove& m);
Frame Encode(const SetBcastPolicy& m);
Frame Encode(const SetSpeedEstimShift& m);
Frame Encode(const SetPosStictionParams& m);
Frame Encode(const GetFirmwareVersion& m);
Frame Encode(const FirmwareVersionReply& m);
Frame Encode(const EncoderPositionReply& m);
Frame Encode(const ControlModeReply& m);
Frame Encode(const PositionBroadcast& m);
Frame Encode(const PidValBroadcast& m);
Frame Encode(const StatusBroadcast& m);
Frame Encode(const CurrentBroadcast& m);
Frame Encode(const VelocityBroadcast& m);
Frame Encode(const PidErrorBroadcast& m);
Frame Encode(const AdditionalStatusBroadcast& m);
Frame Encode(const OverflowBroadcast& m);
Frame Encode(const BootloaderQuery& m);
Frame Encode(const BootloaderReply& m);
/// Any message (an empty frame for std::monostate).
Frame Encode(const Message& m);

// ---- Little-endian field access, shared with the virtual boards. ------------------------------

inline void PutU16(Frame* f, int at, std::uint16_t v) {
  f->data[at] = static_cast<std::uint8_t>(v & 0xFF);
  f->data[at + 1] = static_cast<std::uint8_t>(v >> 8);
}
inline void PutU32(Frame* f, int at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) f->data[at + i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF);
}
inline std::uint16_t GetU16(const Frame& f, int at) {
  return static_cast<std::uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}
inline std::uint32_t GetU32(const Frame& f, int at) {
  return static_cast<std::uint32_t>(f.data[at]) |
         (static_cast<std::uint32_t>(f.data[at + 1]) << 8) |
         (static_cast<std::uint32_t>(f.data[at + 2]) << 16) |
         (static_cast<std::uint32_t>(f.data[at + 3]) << 24);
}

}  // namespace cubreach::icub_can
