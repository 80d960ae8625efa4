#pragma once

/// @file
/// A raw SocketCAN socket bound to one interface: ID filters, error frames decoded into the
/// controller state, own messages off, kernel receive timestamps (SO_TIMESTAMPNS), the
/// kernel's receive-overflow counter (SO_RXQ_OVFL), and non-blocking writes that put frames
/// the kernel refuses with ENOBUFS/EAGAIN into a bounded queue instead of blocking.

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/socketcan/bus.h"
#include "drivers/socketcan/tx_queue.h"

namespace cubreach::socketcan {

/// One acceptance filter: a frame passes when (id & mask) == (filter id & mask), as the kernel's
/// CAN_RAW_FILTER. `inverted` passes the frames that do not match instead.
struct Filter {
  std::uint32_t id{0};
  std::uint32_t mask{0};
  bool inverted{false};
};
/// True when `frame` passes `filters` (empty list: everything), with the kernel's semantics.
bool PassesFilters(const Frame& frame, const std::vector<Filter>& filters);

struct SocketOptions {
  std::string interface { "vcan0" };
  std::vector<Filter> filters{};          ///< empty: receive every data frame
  bool error_frames{true};                ///< subscribe to error frames (CAN_RAW_ERR_FILTER)
  std::uint32_t error_mask{0x1FFFFFFFU};  ///< which error classes (CAN_ERR_MASK = all)
  bool loopback{true};          ///< other sockets on this host see our frames (needed for vcan)
  bool receive_own{false};      ///< this socket also receives what it sent
  bool timestamps{true};        ///< SO_TIMESTAMPNS receive stamps
  int receive_buffer_bytes{0};  ///< SO_RCVBUF; 0 keeps the kernel default
  /// Exceed net.core.rmem_max with SO_RCVBUFFORCE when permitted (CAP_NET_ADMIN), for bursts;
  /// falls back to SO_RCVBUF otherwise.
  bool force_receive_buffer{false};
  int send_buffer_bytes{
      0};  ///< SO_SNDBUF; 0 keeps the default. A small one turns a full socket into EAGAIN
  std::size_t tx_queue_frames{256};  ///< frames kept while the kernel does not take them
};

/// Why opening failed, so callers (and tests) can tell the cases apart.
enum class SocketErrorKind {
  kNoCanSupport,     ///< the kernel has no AF_CAN / CAN_RAW
  kNoSuchInterface,  ///< no network interface of that name
  kNotCan,           ///< the interface exists but is not a CAN device
  kInterfaceDown,    ///< the interface is not up
  kPermission,       ///< the kernel refused (EPERM/EACCES)
  kOther,
};

/// Thrown by RawSocket's constructor; what() says what failed, on which interface, and how to
/// fix it.
class SocketError : public std::runtime_error {
 public:
  SocketError(SocketErrorKind kind, int error_number, const std::string& message)
      : std::runtime_error(message), kind_(kind), errno_(error_number) {}
  SocketErrorKind kind() const { return kind_; }
  int error_number() const { return errno_; }

 private:
  SocketErrorKind kind_;
  int errno_;
};

/// SocketCAN endpoint. Not copyable or movable (the receive buffers point into it).
class RawSocket final : public Bus {
 public:
  /// Opens and binds; throws SocketError.
  explicit RawSocket(const SocketOptions& options);
  ~RawSocket() override;

  const std::string& name() const override { return options_.interface; }
  SendResult Send(const Frame& frame) override;
  BatchResult SendBatch(std::span<const Frame> frames) override;
  std::size_t Flush() override;
  std::size_t Receive(std::span<Frame> out) override;
  bool WaitReadable(std::int64_t timeout_ns) override;
  BusStats stats() const override;
  BusState state() const override { return state_; }

  int fd() const { return fd_; }
  const SocketOptions& options() const { return options_; }

 private:
  enum class WriteOutcome { kSent, kRetryLater, kFailed };
  WriteOutcome WriteOne(const Frame& frame);
  SendResult Defer(const Frame& frame);

  // Frames per recvmmsg/sendmmsg call (UIO_MAXIOV is 1024): where a system call is expensive
  // (user-mode Linux) the batch size is what sets the throughput.
  static constexpr std::size_t kBatch = 1024;
  // cmsg room for a timespec (SO_TIMESTAMPNS) and a uint32 (SO_RXQ_OVFL), with headers.
  static constexpr std::size_t kControlBytes = 64;

  SocketOptions options_;
  int fd_{-1};
  TxQueue tx_queue_;
  BusStats stats_{};
  BusState state_{};
  std::uint32_t last_overflow_count_{0};

  // recvmmsg buffers (headers, frames, control messages), allocated once at open.
  struct Buffers;
  std::unique_ptr<Buffers> buffers_;
};

/// Human description of SocketErrorKind.
const char* ToString(SocketErrorKind kind);

}  // namespace cubreach::socketcan
