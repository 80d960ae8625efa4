#pragma once

/// @file
/// A classic CAN frame as cubreach handles it, independent of the kernel's `struct can_frame`
/// so that the protocol codec stays free of I/O headers. The identifier carries the same flag
/// bits as Linux's `can_id` (extended, remote, error), so conversion is a copy.

#include <array>
#include <cstdint>

namespace cubreach::socketcan {

/// Flag bits in Frame::id, equal to Linux's CAN_EFF_FLAG, CAN_RTR_FLAG and CAN_ERR_FLAG.
inline constexpr std::uint32_t kExtendedFlag = 0x80000000U;
inline constexpr std::uint32_t kRemoteFlag = 0x40000000U;
inline constexpr std::uint32_t kErrorFlag = 0x20000000U;
/// Masks of the identifier itself (standard 11 bits, extended 29 bits).
inline constexpr std::uint32_t kStandardIdMask = 0x7FFU;
inline constexpr std::uint32_t kExtendedIdMask = 0x1FFFFFFFU;
/// Classic CAN carries at most 8 data bytes.
inline constexpr std::uint8_t kMaxDataLength = 8;

/// One frame. Copyable, trivially so: frames travel through lock-free rings.
struct Frame {
  std::uint32_t id{0};  ///< identifier plus kExtendedFlag / kRemoteFlag / kErrorFlag
  std::uint8_t len{0};  ///< data length code, 0..8
  std::array<std::uint8_t, kMaxDataLength> data{};
  /// When the frame was received, CLOCK_REALTIME [ns] as the kernel stamps it (SO_TIMESTAMPNS);
  /// 0 when unknown. For a sent frame, when it was handed to the kernel.
  std::int64_t stamp_ns{0};

  bool extended() const { return (id & kExtendedFlag) != 0; }
  bool remote() const { return (id & kRemoteFlag) != 0; }
  bool error() const { return (id & kErrorFlag) != 0; }
  /// The identifier without flags.
  std::uint32_t raw_id() const { return id & (extended() ? kExtendedIdMask : kStandardIdMask); }
};

/// Same identifier, length and bytes (the timestamp is ignored).
inline bool SameContents(const Frame& a, const Frame& b) {
  if (a.id != b.id || a.len != b.len) return false;
  for (std::uint8_t i = 0; i < a.len && i < kMaxDataLength; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

}  // namespace cubreach::socketcan
