#pragma once

/// @file
/// Decoding of SocketCAN error frames (Linux include/uapi/linux/can/error.h): the error class
/// bits travel in the identifier, the details in the data bytes. Pure functions, no I/O.

#include <cstdint>
#include <string>

#include "drivers/socketcan/bus.h"
#include "drivers/socketcan/frame.h"

namespace cubreach::socketcan {

/// Error classes (bits of the identifier of an error frame), as in linux/can/error.h.
namespace error_class {
inline constexpr std::uint32_t kTxTimeout = 0x001;
inline constexpr std::uint32_t kLostArbitration = 0x002;
inline constexpr std::uint32_t kController = 0x004;
inline constexpr std::uint32_t kProtocol = 0x008;
inline constexpr std::uint32_t kTransceiver = 0x010;
inline constexpr std::uint32_t kNoAck = 0x020;
inline constexpr std::uint32_t kBusOff = 0x040;
inline constexpr std::uint32_t kBusError = 0x080;
inline constexpr std::uint32_t kRestarted = 0x100;
inline constexpr std::uint32_t kCounters = 0x200;   ///< data[6] / data[7] hold TX / RX error counts
inline constexpr std::uint32_t kAll = 0x1FFFFFFFU;  ///< CAN_ERR_MASK
}  // namespace error_class

/// Controller problem bits (data[1] of a kController error frame).
namespace controller_problem {
inline constexpr std::uint8_t kRxOverflow = 0x01;
inline constexpr std::uint8_t kTxOverflow = 0x02;
inline constexpr std::uint8_t kRxWarning = 0x04;
inline constexpr std::uint8_t kTxWarning = 0x08;
inline constexpr std::uint8_t kRxPassive = 0x10;
inline constexpr std::uint8_t kTxPassive = 0x20;
inline constexpr std::uint8_t kActive = 0x40;  ///< back to error-active (newer kernels)
}  // namespace controller_problem

/// The contents of one error frame.
struct ErrorFrameInfo {
  std::uint32_t classes{0};           ///< error_class bits
  std::uint8_t arbitration_bit{0};    ///< data[0]: bit where arbitration was lost (0 = unknown)
  std::uint8_t controller{0};         ///< data[1]: controller_problem bits
  std::uint8_t protocol_type{0};      ///< data[2]: CAN_ERR_PROT_* type bits
  std::uint8_t protocol_location{0};  ///< data[3]: CAN_ERR_PROT_LOC_* location
  std::uint8_t transceiver{0};        ///< data[4]: CAN_ERR_TRX_* status
  bool counters_valid{false};         ///< kCounters was set
  std::uint8_t tx_error_count{0};     ///< data[6]
  std::uint8_t rx_error_count{0};     ///< data[7]

  bool has(std::uint32_t error_class_bit) const { return (classes & error_class_bit) != 0; }
};

/// Decodes an error frame (`frame.error()` must be true; other frames give all zeros).
ErrorFrameInfo DecodeErrorFrame(const Frame& frame);

/// Builds the error frame the kernel would deliver for `info` (for tests and fault injection).
Frame EncodeErrorFrame(const ErrorFrameInfo& info);

/// Folds one error frame into the controller state and the counters. Real-time safe.
void ApplyErrorFrame(const ErrorFrameInfo& info, std::int64_t stamp_ns, BusState* state,
                     BusStats* stats);

/// Counts one received frame: an error frame goes through ApplyErrorFrame, any other is a
/// received data frame. Real-time safe.
inline void CountReceived(const Frame& frame, BusState* state, BusStats* stats) {
  if (frame.error()) {
    ApplyErrorFrame(DecodeErrorFrame(frame), frame.stamp_ns, state, stats);
  } else {
    ++stats->rx_frames;
  }
}

/// "bus-off; controller: RX passive, TX passive; counters TX 130 RX 0" (not real-time).
std::string DescribeErrorFrame(const ErrorFrameInfo& info);

}  // namespace cubreach::socketcan
