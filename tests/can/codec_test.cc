// The iCub CAN codec: table-driven tests against byte strings written by hand from the protocol
// reference (docs/can.md; icub-can-protocol.md §1-9), round trips for every message type, and
// the decoder's rejections.

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "drivers/icub_can/codec.h"

namespace cubreach::icub_can {
namespace {

using socketcan::Frame;

Frame Bytes(std::uint32_t id, std::vector<std::uint8_t> data) {
  Frame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(data.size());
  for (std::size_t i = 0; i < data.size(); ++i) f.data[i] = data[i];
  return f;
}

std::string Hex(const Frame& f) {
  std::string s;
  char buf[8];
  std::snprintf(buf, sizeof buf, "%03X#", f.id);
  s += buf;
  for (int i = 0; i < f.len; ++i) {
    std::snprintf(buf, sizeof buf, "%02X", f.data[i]);
    s += buf;
  }
  return s;
}

struct Case {
  const char* what;
  Message message;
  Frame frame;
};

// Every row: the message, and the frame the reference's layout gives for it.
std::vector<Case> Table() {
  return {
      {"SET_CONTROL_MODE position, board 1 axis 0", SetControlMode{{1, 0}, mode::kPosition},
       Bytes(0x001, {0x09, 0x01})},
      {"SET_CONTROL_MODE idle, board 3 axis 1 (axis bit 0x80)", SetControlMode{{3, 1}, mode::kIdle},
       Bytes(0x003, {0x89, 0x00})},
      {"SET_CONTROL_MODE direct, board 14 axis 0", SetControlMode{{14, 0}, mode::kDirect},
       Bytes(0x00E, {0x09, 0x08})},
      {"POSITION_MOVE 2048 ticks at speed 100", PositionMove{{1, 0}, 2048, 100},
       Bytes(0x001, {0x1B, 0x00, 0x08, 0x00, 0x00, 0x64, 0x00})},
      {"POSITION_MOVE -63600 ticks (little-endian two's complement), axis 1",
       PositionMove{{2, 1}, -63600, 1}, Bytes(0x002, {0x9B, 0x90, 0x07, 0xFF, 0xFF, 0x01, 0x00})},
      {"VELOCITY_MOVE speed 256 accel 1", VelocityMove{{4, 0}, 256, 1},
       Bytes(0x004, {0x1C, 0x00, 0x01, 0x01, 0x00})},
      {"VELOCITY_MOVE negative speed", VelocityMove{{4, 1}, -2, 300},
       Bytes(0x004, {0x9C, 0xFE, 0xFF, 0x2C, 0x01})},
      {"SET_COMMAND_POSITION 0x12345678, axis 1", SetCommandPosition{{1, 1}, 0x12345678},
       Bytes(0x001, {0xBE, 0x78, 0x56, 0x34, 0x12})},
      {"SET_MIN_POSITION -1", SetMinPosition{{2, 0}, -1}, Bytes(0x002, {0x40, 0xFF, 0xFF, 0xFF, 0xFF})},
      {"SET_MAX_POSITION 4096", SetMaxPosition{{2, 0}, 4096}, Bytes(0x002, {0x42, 0x00, 0x10, 0x00, 0x00})},
      {"SET_BCAST_POLICY position|status|overflow|print = 0x35", SetBcastPolicy{{1, 0}, 0x35},
       Bytes(0x001, {0x49, 0x35, 0x00, 0x00, 0x00})},
      {"SET_CURRENT_LIMIT 485", SetCurrentLimit{{3, 0}, 485}, Bytes(0x003, {0x48, 0xE5, 0x01, 0x00, 0x00})},
      {"SET_VEL_SHIFT 8", SetVelShift{{1, 0}, 8}, Bytes(0x001, {0x4A, 0x08, 0x00})},
      {"SET_VEL_TIMEOUT 100 ms", SetVelTimeout{{1, 1}, 100}, Bytes(0x001, {0xD6, 0x64, 0x00})},
      {"SET_P_GAIN 32000", SetPGain{{1, 0}, 32000}, Bytes(0x001, {0x1E, 0x00, 0x7D})},
      {"SET_D_GAIN 50", SetDGain{{1, 0}, 50}, Bytes(0x001, {0x20, 0x32, 0x00})},
      {"SET_I_GAIN -3", SetIGain{{1, 0}, -3}, Bytes(0x001, {0x22, 0xFD, 0xFF})},
      {"SET_ILIM_GAIN 1333", SetIlimGain{{1, 0}, 1333}, Bytes(0x001, {0x24, 0x35, 0x05})},
      {"SET_OFFSET 0", SetOffset{{1, 0}, 0}, Bytes(0x001, {0x26, 0x00, 0x00})},
      {"SET_SCALE 13", SetScale{{1, 0}, 13}, Bytes(0x001, {0x28, 0x0D, 0x00})},
      {"SET_TLIM 1333", SetTlim{{1, 0}, 1333}, Bytes(0x001, {0x2A, 0x35, 0x05})},
      {"SET_POS_STICTION_PARAMS 10 / -10", SetPosStictionParams{{1, 0}, 10, -10},
       Bytes(0x001, {0x5D, 0x0A, 0x00, 0xF6, 0xFF})},
      {"SET_SPEED_ESTIM_SHIFT 5 5 0 0", SetSpeedEstimShift{{1, 0}, 5, 5, 0, 0},
       Bytes(0x001, {0x0E, 0x05, 0x05, 0x00, 0x00})},
      {"STOP_TRAJECTORY axis 1 (DLC 1)", StopTrajectory{{2, 1}}, Bytes(0x002, {0xAE})},
      {"GET_FIRMWARE_VERSION with the host's protocol 1.6", GetFirmwareVersion{{1, 0}, 1, 6},
       Bytes(0x001, {0x5B, 0x01, 0x06})},
      {"GET_ENCODER_POSITION", GetEncoderPosition{{5, 0}}, Bytes(0x005, {0x14})},
      {"GET_CONTROL_MODE axis 1", GetControlMode{{5, 1}}, Bytes(0x005, {0x87})},
      // Replies: class 0, source = board, destination = host 0, data[0] unchanged.
      {"GET_FIRMWARE_VERSION reply: MC4, fw 1.0x57 build 42, protocol 1.6, acknowledged",
       FirmwareVersionReply{{1, 0}, kBoardType4dc, 1, 0x57, 42, 1, 6, true},
       Bytes(0x010, {0x5B, 0x03, 0x01, 0x57, 0x2A, 0x01, 0x06, 0x01})},
      {"GET_ENCODER_POSITION reply: 2048 ticks, speed -10", EncoderPositionReply{{2, 1}, 2048, -10},
       Bytes(0x020, {0x94, 0x00, 0x08, 0x00, 0x00, 0xF6, 0xFF})},
      {"GET_CONTROL_MODE reply: direct", ControlModeReply{{3, 0}, mode::kDirect},
       Bytes(0x030, {0x07, 0x08, 0x00})},
      // Broadcasts: 0x100 | board << 4 | type.
      {"POSITION from board 1: 2048 and -63600", PositionBroadcast{1, {2048, -63600}},
       Bytes(0x111, {0x00, 0x08, 0x00, 0x00, 0x90, 0x07, 0xFF, 0xFF})},
      {"PID_VAL from board 2", PidValBroadcast{2, {100, -100}, {0, 7}},
       Bytes(0x122, {0x64, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0x07, 0x00})},
      {"STATUS from board 3: axis 0 overcurrent in position, axis 1 hwFault, CAN bus-off",
       StatusBroadcast{3, {axis_fault::kOverCurrent, 0}, {mode::kPosition, mode::kHwFault},
                       can_status::kBusOff, 0, 5, 6},
       Bytes(0x133, {0x08, 0x01, 0x00, 0xA0, 0x02, 0x00, 0x05, 0x06})},
      {"CURRENT from board 4 (bytes 4..7 zero)", CurrentBroadcast{4, {300, -1}},
       Bytes(0x144, {0x2C, 0x01, 0xFF, 0xFF, 0x00, 0x00, 0x00, 0x00})},
      {"VELOCITY from board 1", VelocityBroadcast{1, {1, 2}, {3, 4}},
       Bytes(0x117, {0x01, 0x00, 0x02, 0x00, 0x03, 0x00, 0x04, 0x00})},
      {"PID_ERROR from board 1", PidErrorBroadcast{1, {-5, 5}, {0, 0}},
       Bytes(0x118, {0xFB, 0xFF, 0x05, 0x00, 0x00, 0x00, 0x00, 0x00})},
      {"ADDITIONAL_STATUS: axis 0 stiff, axis 1 compliant", AdditionalStatusBroadcast{1, {0, 1}},
       Bytes(0x11C, {0x10})},
      {"OVERFLOW from board 6", OverflowBroadcast{6}, Bytes(0x165, {})},
      // Bootloader: 0x700 | source << 4 | destination.
      {"bootloader broadcast to every board", BootloaderQuery{0, kBroadcastAddress}, Bytes(0x70F, {0xFF})},
      {"bootloader reply from board 5", BootloaderReply{5, 0, kBoardType4dc, 1, 0x57, 42},
       Bytes(0x750, {0xFF, 0x03, 0x01, 0x57, 0x2A})},
  };
}

TEST(CodecTable, EncodesTheReferenceBytes) {
  for (const Case& c : Table()) {
    const Frame f = Encode(c.message);
    EXPECT_EQ(Hex(f), Hex(c.frame)) << c.what;
  }
}

TEST(CodecTable, DecodesTheReferenceBytes) {
  for (const Case& c : Table()) {
    const Decoded d = Decode(c.frame);
    ASSERT_TRUE(d.ok()) << c.what << ": " << ToString(d.error);
    EXPECT_EQ(d.message.index(), c.message.index()) << c.what;
    EXPECT_TRUE(d.message == c.message) << c.what;
  }
}

TEST(CodecTable, CoversEveryMessageType) {
  std::set<std::size_t> covered;
  for (const Case& c : Table()) covered.insert(c.message.index());
  for (std::size_t i = 1; i < std::variant_size_v<Message>; ++i) {
    EXPECT_TRUE(covered.count(i) == 1) << "no table row for message alternative " << i;
  }
}

// Random field values for each alternative, encoded and decoded again.
template <typename T>
T Random(std::mt19937& rng);

std::uint8_t Board(std::mt19937& rng) { return static_cast<std::uint8_t>(1 + rng() % 14); }
AxisAddress Axis(std::mt19937& rng) { return {Board(rng), static_cast<std::uint8_t>(rng() % 2)}; }
std::int16_t I16(std::mt19937& rng) { return static_cast<std::int16_t>(rng()); }
std::int32_t I32(std::mt19937& rng) { return static_cast<std::int32_t>(rng()); }
std::uint8_t U8(std::mt19937& rng) { return static_cast<std::uint8_t>(rng()); }

Message RandomMessage(std::size_t index, std::mt19937& rng) {
  switch (index) {
    case 1: return SetControlMode{Axis(rng), U8(rng)};
    case 2: return PositionMove{Axis(rng), I32(rng), I16(rng)};
    case 3: return VelocityMove{Axis(rng), I16(rng), I16(rng)};
    case 4: return SetCommandPosition{Axis(rng), I32(rng)};
    case 5: return SetMinPosition{Axis(rng), I32(rng)};
    case 6: return SetMaxPosition{Axis(rng), I32(rng)};
    case 7: return SetBcastPolicy{Axis(rng), static_cast<std::uint32_t>(rng())};
    case 8: return SetCurrentLimit{Axis(rng), I32(rng)};
    case 9: return SetVelShift{Axis(rng), I16(rng)};
    case 10: return SetVelTimeout{Axis(rng), I16(rng)};
    case 11: return SetPGain{Axis(rng), I16(rng)};
    case 12: return SetDGain{Axis(rng), I16(rng)};
    case 13: return SetIGain{Axis(rng), I16(rng)};
    case 14: return SetIlimGain{Axis(rng), I16(rng)};
    case 15: return SetOffset{Axis(rng), I16(rng)};
    case 16: return SetScale{Axis(rng), I16(rng)};
    case 17: return SetTlim{Axis(rng), I16(rng)};
    case 18: return SetPosStictionParams{Axis(rng), I16(rng), I16(rng)};
    case 19: return SetSpeedEstimShift{Axis(rng), U8(rng), U8(rng), U8(rng), U8(rng)};
    case 20: return StopTrajectory{Axis(rng)};
    case 21: return GetFirmwareVersion{Axis(rng), U8(rng), U8(rng)};
    case 22: return GetEncoderPosition{Axis(rng)};
    case 23: return GetControlMode{Axis(rng)};
    case 24:
      return FirmwareVersionReply{Axis(rng), U8(rng), U8(rng), U8(rng), U8(rng), U8(rng), U8(rng),
                                  (rng() & 1) != 0};
    case 25: return EncoderPositionReply{Axis(rng), I32(rng), I16(rng)};
    case 26: return ControlModeReply{Axis(rng), U8(rng)};
    case 27: return PositionBroadcast{Board(rng), {I32(rng), I32(rng)}};
    case 28: return PidValBroadcast{Board(rng), {I16(rng), I16(rng)}, {I16(rng), I16(rng)}};
    case 29:
      return StatusBroadcast{Board(rng), {U8(rng), U8(rng)}, {U8(rng), U8(rng)}, U8(rng), U8(rng),
                             U8(rng), U8(rng)};
    case 30: return CurrentBroadcast{Board(rng), {I16(rng), I16(rng)}};
    case 31: return VelocityBroadcast{Board(rng), {I16(rng), I16(rng)}, {I16(rng), I16(rng)}};
    case 32: return PidErrorBroadcast{Board(rng), {I16(rng), I16(rng)}, {I16(rng), I16(rng)}};
    case 33:
      return AdditionalStatusBroadcast{
          Board(rng), {static_cast<std::uint8_t>(rng() % 16), static_cast<std::uint8_t>(rng() % 16)}};
    case 34: return OverflowBroadcast{Board(rng)};
    case 35:
      return BootloaderQuery{0, (rng() & 1) != 0 ? kBroadcastAddress : Board(rng)};
    case 36:
      return BootloaderReply{Board(rng), static_cast<std::uint8_t>(rng() % 16), U8(rng), U8(rng),
                             U8(rng), U8(rng)};
    default: return std::monostate{};
  }
}

TEST(CodecRoundTrip, EveryMessageTypeSurvivesEncodeThenDecode) {
  std::mt19937 rng(20240501);
  ASSERT_EQ(std::variant_size_v<Message>, 37u) << "a message type was added: extend RandomMessage";
  for (std::size_t index = 1; index < std::variant_size_v<Message>; ++index) {
    for (int trial = 0; trial < 200; ++trial) {
      const Message m = RandomMessage(index, rng);
      ASSERT_EQ(m.index(), index);
      const Frame f = Encode(m);
      const Decoded d = Decode(f);
      ASSERT_TRUE(d.ok()) << "alternative " << index << " frame " << Hex(f) << ": " << ToString(d.error);
      ASSERT_TRUE(d.message == m) << "alternative " << index << " frame " << Hex(f);
      // And the bytes are a fixed point.
      ASSERT_TRUE(socketcan::SameContents(Encode(d.message), f));
    }
  }
}

TEST(CodecDecode, RejectsWrongLengths) {
  // Each message with one byte too few and one too many.
  for (const Case& c : Table()) {
    if (std::holds_alternative<OverflowBroadcast>(c.message)) continue;  // any length
    Frame shorter = c.frame;
    if (shorter.len > 1) {
      --shorter.len;
      EXPECT_EQ(Decode(shorter).error, DecodeError::kBadLength) << c.what << " shortened";
    }
    Frame longer = c.frame;
    if (longer.len < 8) {
      ++longer.len;
      EXPECT_EQ(Decode(longer).error, DecodeError::kBadLength) << c.what << " lengthened";
    }
  }
  Frame f = Bytes(0x001, {});
  EXPECT_EQ(Decode(f).error, DecodeError::kBadLength) << "polling frame without opcode";
  f = Bytes(0x111, {1, 2, 3, 4, 5, 6, 7, 8});
  f.len = 9;
  EXPECT_EQ(Decode(f).error, DecodeError::kBadLength) << "DLC above 8";
}

TEST(CodecDecode, RejectsImpossibleAddresses) {
  EXPECT_EQ(Decode(Bytes(0x012, {0x09, 0x01})).error, DecodeError::kBadAddress) << "board to board";
  EXPECT_EQ(Decode(Bytes(0x000, {0x09, 0x01})).error, DecodeError::kBadAddress) << "host to host";
  EXPECT_EQ(Decode(Bytes(0x00F, {0x09, 0x01})).error, DecodeError::kBadAddress) << "polling to 0xF";
  EXPECT_EQ(Decode(Bytes(0x0F0, {0x07, 0x01, 0x00})).error, DecodeError::kBadAddress) << "reply from 0xF";
  EXPECT_EQ(Decode(Bytes(0x101, {0, 0, 0, 0, 0, 0, 0, 0})).error, DecodeError::kBadAddress)
      << "broadcast from address 0";
  EXPECT_EQ(Decode(Bytes(0x700, {0xFF})).error, DecodeError::kBadAddress) << "bootloader host to host";
}

TEST(CodecDecode, ReportsOtherTrafficAsUnsupportedNotMalformed) {
  EXPECT_EQ(Decode(Bytes(0x001, {0x1F})).error, DecodeError::kUnsupported) << "GET_P_GAIN";
  EXPECT_EQ(Decode(Bytes(0x010, {0x1F, 0x00, 0x7D})).error, DecodeError::kUnsupported)
      << "GET_P_GAIN reply";
  EXPECT_EQ(Decode(Bytes(0x11A, {0, 0, 0, 0, 0, 0, 0, 0})).error, DecodeError::kUnsupported)
      << "MOTOR_POSITION";
  EXPECT_EQ(Decode(Bytes(0x35A, {0, 0, 0, 0, 0, 0})).error, DecodeError::kUnsupported)
      << "strain FORCE_VECTOR (class 3)";
  EXPECT_EQ(Decode(Bytes(0x70F, {0x04})).error, DecodeError::kUnsupported) << "bootloader ping";
}

TEST(CodecDecode, RejectsNonStandardFrames) {
  Frame f = Bytes(0x001, {0x09, 0x01});
  f.id |= socketcan::kExtendedFlag;
  EXPECT_EQ(Decode(f).error, DecodeError::kNotStandard);
  f.id = 0x001 | socketcan::kRemoteFlag;
  EXPECT_EQ(Decode(f).error, DecodeError::kNotStandard);
  f.id = socketcan::kErrorFlag | 0x40;
  EXPECT_EQ(Decode(f).error, DecodeError::kNotStandard);
}

TEST(CodecDecode, FirmwareReplyAckByteMustBeBoolean) {
  EXPECT_EQ(Decode(Bytes(0x010, {0x5B, 0x03, 0x01, 0x57, 0x2A, 0x01, 0x06, 0x07})).error,
            DecodeError::kBadValue);
}

TEST(CodecIds, LayoutIsClassSourceLow) {
  EXPECT_EQ(MakeId(kClassPeriodicMotorControl, 3, 1), 0x131u);
  EXPECT_EQ(IdClass(0x7F3), 7);
  EXPECT_EQ(IdSource(0x7F3), 0xF);
  EXPECT_EQ(IdLow(0x7F3), 3);
  EXPECT_EQ(BroadcastBit(PeriodicType::kPosition), 0x001u);  // not 0x002, whatever old comments say
  EXPECT_EQ(BroadcastBit(PeriodicType::kStatus), 0x004u);
  EXPECT_EQ(BroadcastBit(PeriodicType::kAdditionalStatus), 0x800u);
}

TEST(CodecModes, NamesAndKnownValues) {
  EXPECT_STREQ(mode::Name(mode::kHwFault), "hwFault");
  EXPECT_STREQ(mode::Name(0x3C), "unknown");
  EXPECT_TRUE(mode::IsKnown(mode::kDirect));
  EXPECT_FALSE(mode::IsKnown(0x3C));
}

}  // namespace
}  // namespace cubreach::icub_can
