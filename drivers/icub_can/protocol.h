#pragma once

/// @file
/// Constants of the iCub CAN motor-control protocol, as the DSP56F807 boards (MC4/4DC, 2BLL)
/// and the reference host driver canBusMotionControl speak it. Values from
/// robotology/icub-firmware-shared `iCubCanProto_*.h`, icub-firmware
/// `motorControllerDsp56f807/common_source_code/`, icub-main `canBusMotionControl`
/// (see docs/can.md for the list of sources).

#include <cstdint>

namespace cubreach::icub_can {

// ---- Identifier: 11 bits, `class(3) | source(4) | destination or message type(4)`. --------
inline constexpr std::uint8_t kClassPollingMotorControl = 0x0;
inline constexpr std::uint8_t kClassPeriodicMotorControl = 0x1;
inline constexpr std::uint8_t kClassPollingAnalogSensor = 0x2;
inline constexpr std::uint8_t kClassPeriodicAnalogSensor = 0x3;
inline constexpr std::uint8_t kClassBootloader = 0x7;

inline constexpr std::uint8_t kHostAddress = 0x0;       ///< CanMyAddress in every config
inline constexpr std::uint8_t kBroadcastAddress = 0xF;  ///< bootloader broadcast
inline constexpr std::uint8_t kMinBoardAddress = 1;
inline constexpr std::uint8_t kMaxBoardAddress = 14;

constexpr std::uint8_t IdClass(std::uint32_t id) {
  return static_cast<std::uint8_t>((id >> 8) & 0x7);
}
constexpr std::uint8_t IdSource(std::uint32_t id) {
  return static_cast<std::uint8_t>((id >> 4) & 0xF);
}
constexpr std::uint8_t IdLow(std::uint32_t id) {
  return static_cast<std::uint8_t>(id & 0xF);
}
constexpr std::uint32_t MakeId(std::uint8_t cls, std::uint8_t source, std::uint8_t low) {
  return (static_cast<std::uint32_t>(cls & 0x7) << 8) |
         (static_cast<std::uint32_t>(source & 0xF) << 4) | (low & 0xFu);
}

/// data[0] of a polling frame: bit 7 selects axis 1, bits 6..0 carry the opcode.
inline constexpr std::uint8_t kAxisBit = 0x80;
inline constexpr std::uint8_t kOpcodeMask = 0x7F;

/// Polling opcodes (`ICUBCANPROTO_POL_MC_CMD__*`), the subset cubreach speaks plus neighbours
/// it recognises.
enum class Opcode : std::uint8_t {
  kNoMessage = 0,
  kGetControlMode = 7,
  kMotionDone = 8,
  kSetControlMode = 9,
  kSetSpeedEstimShift = 14,
  kGetEncoderPosition = 20,
  kPositionMove = 27,
  kVelocityMove = 28,
  kSetPGain = 30,
  kSetDGain = 32,
  kSetIGain = 34,
  kSetIlimGain = 36,
  kSetOffset = 38,
  kSetScale = 40,
  kSetTlim = 42,
  kStopTrajectory = 46,
  kSetCommandPosition = 62,
  kSetMinPosition = 64,
  kSetMaxPosition = 66,
  kSetCurrentLimit = 72,
  kSetBcastPolicy = 73,
  kSetVelShift = 74,
  kSetVelTimeout = 86,
  kGetFirmwareVersion = 91,
  kSetPosStictionParams = 93,
};

/// Periodic message types (low nibble of a class-1 identifier, `ICUBCANPROTO_PER_MC_MSG__*`).
enum class PeriodicType : std::uint8_t {
  kPosition = 1,
  kPidVal = 2,
  kStatus = 3,
  kCurrent = 4,
  kOverflow = 5,
  kPrint = 6,
  kVelocity = 7,
  kPidError = 8,
  kDebug = 9,
  kMotorPosition = 10,
  kMotorSpeed = 11,
  kAdditionalStatus = 12,
};
/// SET_BCAST_POLICY enables type t with bit (t − 1) of its 32-bit mask.
constexpr std::uint32_t BroadcastBit(PeriodicType type) {
  return 1u << (static_cast<std::uint8_t>(type) - 1);
}

/// Control-mode byte (`icubCanProto_controlmode_t`): SET_CONTROL_MODE, STATUS, GET_CONTROL_MODE.
namespace mode {
inline constexpr std::uint8_t kIdle = 0x00;
inline constexpr std::uint8_t kPosition = 0x01;
inline constexpr std::uint8_t kVelocity = 0x02;
inline constexpr std::uint8_t kTorque = 0x03;
inline constexpr std::uint8_t kImpedancePos = 0x04;
inline constexpr std::uint8_t kImpedanceVel = 0x05;
inline constexpr std::uint8_t kCurrent = 0x06;
inline constexpr std::uint8_t kMixed = 0x07;
inline constexpr std::uint8_t kDirect = 0x08;
inline constexpr std::uint8_t kForceIdle = 0x09;
inline constexpr std::uint8_t kSpeedVoltage = 0x0A;
inline constexpr std::uint8_t kSpeedCurrent = 0x0B;
inline constexpr std::uint8_t kOpenLoop = 0x50;
inline constexpr std::uint8_t kCalibration = 0x60;
inline constexpr std::uint8_t kHwFault = 0xA0;
inline constexpr std::uint8_t kNotConfigured = 0xB0;
inline constexpr std::uint8_t kConfigured = 0xB1;
inline constexpr std::uint8_t kNoRequest = 0xB2;
inline constexpr std::uint8_t kUnknownError = 0xFF;
/// True for a value the protocol defines.
bool IsKnown(std::uint8_t value);
/// "position", "hwFault", or "0x3c".
const char* Name(std::uint8_t value);
}  // namespace mode

/// STATUS byte [0]/[2]: per-axis fault flags.
namespace axis_fault {
inline constexpr std::uint8_t kUnderVoltage = 0x01;
inline constexpr std::uint8_t kOverload = 0x02;
inline constexpr std::uint8_t kExternal = 0x04;
inline constexpr std::uint8_t kOverCurrent = 0x08;
inline constexpr std::uint8_t kHallSensor = 0x10;
inline constexpr std::uint8_t kAbsEncoder = 0x20;
inline constexpr std::uint8_t kOpticalEncoder = 0x40;
}  // namespace axis_fault
/// STATUS byte [4]: the board's CAN status.
namespace can_status {
inline constexpr std::uint8_t kTxOverflow = 0x01;
inline constexpr std::uint8_t kBusOff = 0x02;
inline constexpr std::uint8_t kTxError = 0x04;
inline constexpr std::uint8_t kRxError = 0x08;
inline constexpr std::uint8_t kTxOverrun = 0x10;
inline constexpr std::uint8_t kRxWarning = 0x20;
inline constexpr std::uint8_t kRxOverrun = 0x40;
}  // namespace can_status
/// STATUS byte [5]: board status.
namespace board_status {
inline constexpr std::uint8_t kMainLoopOverflow = 0x01;
inline constexpr std::uint8_t kOverTempCh1 = 0x02;
inline constexpr std::uint8_t kOverTempCh2 = 0x04;
inline constexpr std::uint8_t kTempErrorCh1 = 0x08;
inline constexpr std::uint8_t kTempErrorCh2 = 0x10;
}  // namespace board_status

/// Bootloader class, data[0].
inline constexpr std::uint8_t kBootloaderBroadcast = 0xFF;

/// Board types (`icubCanProto_boardType_t`) reported by the bootloader and firmware replies.
inline constexpr std::uint8_t kBoardType4dc = 3;  ///< MC4
inline constexpr std::uint8_t kBoardTypeBll = 4;  ///< 2BLL / 2BLLDC

/// Protocol version the host speaks (icub-main motionControlLib/messages.h).
inline constexpr std::uint8_t kProtocolMajor = 1;
inline constexpr std::uint8_t kProtocolMinor = 6;

/// Board firmware broadcast timing: control loop every 1 ms, broadcasts spread over
/// CAN_SYNCHRO_STEPS slots (5 on MC4 and 2BLLDC, 4 on 2BLL), STATUS forced every 5 s.
inline constexpr int kMc4SynchroSteps = 5;
inline constexpr int kBllSynchroSteps = 4;
inline constexpr std::int64_t kBoardStatusPeriodMs = 5000;

}  // namespace cubreach::icub_can
