#pragma once

/// @file
/// A CAN endpoint as the drivers see it: non-blocking send and receive, the bus state learnt
/// from error frames, and counters. RawSocket is the SocketCAN implementation; MemoryBus is an
/// in-process one for the tests that cannot reach a kernel with CAN (sanitizer builds), and
/// ReplayBus plays back a recorded log.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "drivers/socketcan/frame.h"

namespace cubreach::socketcan {

/// What happened to a frame handed to Bus::Send.
enum class SendResult {
  kSent,     ///< accepted by the kernel (or the bus) now
  kQueued,   ///< the bus is not draining (ENOBUFS/EAGAIN): kept in the bounded TX queue
  kDropped,  ///< the TX queue was full: the oldest queued frame was dropped to make room
  kError,    ///< refused for another reason (interface down, bad frame): counted, not queued
};
const char* ToString(SendResult result);

/// What happened to a batch handed to Bus::SendBatch.
struct BatchResult {
  std::size_t sent{0};
  std::size_t queued{0};
  std::size_t dropped{0};
  std::size_t errors{0};
  bool all_sent() const { return queued == 0 && dropped == 0 && errors == 0; }
  void Add(SendResult r) {
    switch (r) {
      case SendResult::kSent:
        ++sent;
        break;
      case SendResult::kQueued:
        ++queued;
        break;
      case SendResult::kDropped:
        ++dropped;
        break;
      case SendResult::kError:
        ++errors;
        break;
    }
  }
};

/// Error state of the CAN controller, as error frames report it.
enum class ControllerState {
  kActive,   ///< error-active: normal operation
  kWarning,  ///< an error counter reached the warning level (96)
  kPassive,  ///< an error counter is above 127: the controller may no longer flag errors
  kBusOff,   ///< transmit error counter above 255: the controller has left the bus
};
const char* ToString(ControllerState state);

/// Counters of one endpoint, monotonically increasing from Open.
struct BusStats {
  std::uint64_t rx_frames{0};        ///< data frames received
  std::uint64_t rx_error_frames{0};  ///< error frames received (decoded into the state)
  std::uint64_t rx_overflow_drops{
      0};  ///< frames the kernel dropped because our receive queue was full (SO_RXQ_OVFL)
  std::uint64_t tx_frames{0};            ///< frames accepted by the kernel
  std::uint64_t tx_deferred{0};          ///< sends that met ENOBUFS/EAGAIN and went to the TX queue
  std::uint64_t tx_dropped{0};           ///< frames dropped because the TX queue was full
  std::uint64_t tx_errors{0};            ///< sends refused for another reason
  std::uint64_t tx_queue_depth{0};       ///< frames waiting in the TX queue now
  std::uint64_t tx_queue_high_water{0};  ///< most frames ever waiting
  // From error frames, per class (Linux include/uapi/linux/can/error.h).
  std::uint64_t bus_off{0};
  std::uint64_t error_passive{0};
  std::uint64_t error_warning{0};
  std::uint64_t controller_problems{0};      ///< CAN_ERR_CRTL frames (overflows, warnings, passive)
  std::uint64_t rx_controller_overflows{0};  ///< CAN_ERR_CRTL_RX_OVERFLOW
  std::uint64_t tx_controller_overflows{0};  ///< CAN_ERR_CRTL_TX_OVERFLOW
  std::uint64_t protocol_violations{0};
  std::uint64_t transceiver_problems{0};
  std::uint64_t no_ack{0};
  std::uint64_t lost_arbitration{0};
  std::uint64_t bus_errors{0};
  std::uint64_t tx_timeouts{0};
  std::uint64_t restarts{0};
};

/// The controller state and the error counters last reported.
struct BusState {
  ControllerState controller{ControllerState::kActive};
  std::uint8_t tx_error_count{0};  ///< from error frames with CAN_ERR_CNT, else 0
  std::uint8_t rx_error_count{0};
  std::int64_t changed_ns{0};  ///< stamp of the error frame that set `controller`
};

/// One CAN endpoint. Not copyable. Send, Flush and Receive never block; one thread at a time
/// may use an endpoint (the owner serialises).
class Bus {
 public:
  Bus() = default;
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;
  virtual ~Bus() = default;

  /// Interface name ("vcan0") or a description of the endpoint.
  virtual const std::string& name() const = 0;

  /// Sends `frame` now, or queues it when the bus is not draining. Real-time safe.
  virtual SendResult Send(const Frame& frame) = 0;

  /// Sends several frames in order, with as few system calls as the endpoint allows (one
  /// sendmmsg for a socket). Same queueing rules as Send. Real-time safe.
  virtual BatchResult SendBatch(std::span<const Frame> frames) {
    BatchResult result;
    for (const Frame& f : frames) result.Add(Send(f));
    return result;
  }

  /// Retries the queued frames, oldest first; returns how many left the queue. Real-time safe.
  virtual std::size_t Flush() = 0;

  /// Moves up to out.size() received frames (data and error frames) into `out` without
  /// waiting; returns how many. Error frames also update state(). Real-time safe.
  virtual std::size_t Receive(std::span<Frame> out) = 0;

  /// Waits up to `timeout_ns` for a frame to be receivable (false on timeout). Blocks: for
  /// non-real-time threads only.
  virtual bool WaitReadable(std::int64_t timeout_ns) = 0;

  virtual BusStats stats() const = 0;
  virtual BusState state() const = 0;
};

}  // namespace cubreach::socketcan
