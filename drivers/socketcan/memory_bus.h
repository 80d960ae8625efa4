#pragma once

/// @file
/// An in-process CAN bus: every frame one endpoint sends is delivered to every other endpoint
/// of the same hub (like vcan with loopback on and own messages off), with bounded receive
/// queues whose overflows are counted. For tests that cannot reach a kernel with CAN — in
/// particular the AddressSanitizer build, which cannot run inside user-mode Linux — so that the
/// protocol, backend and virtual-board code above the socket is exercised there too. The real
/// transport is RawSocket; this one uses a mutex and is not meant for a real-time thread.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/socketcan/bus.h"
#include "drivers/socketcan/raw_socket.h"
#include "drivers/socketcan/tx_queue.h"

namespace cubreach::socketcan {

class MemoryBus;

/// The shared medium. Create with std::make_shared; endpoints keep it alive.
class MemoryBusHub : public std::enable_shared_from_this<MemoryBusHub> {
 public:
  explicit MemoryBusHub(std::string name = "membus") : name_(std::move(name)) {}

  struct EndpointOptions {
    std::vector<Filter> filters{};
    bool error_frames{true};
    std::size_t receive_queue_frames{4096};  ///< like a socket's receive buffer
    std::size_t tx_queue_frames{256};
  };
  /// A new endpoint on this bus.
  std::unique_ptr<MemoryBus> Connect(const EndpointOptions& options);
  std::unique_ptr<MemoryBus> Connect() { return Connect(EndpointOptions{}); }

  /// When false, sends are refused as by a full kernel queue (ENOBUFS), to exercise the TX
  /// queue; frames queued meanwhile go out at the next Flush after it is set back to true.
  void SetDraining(bool draining);
  const std::string& name() const { return name_; }

 private:
  friend class MemoryBus;
  bool Deliver(const MemoryBus* from, const Frame& frame);
  void Disconnect(MemoryBus* endpoint);

  std::string name_;
  std::mutex mutex_;
  std::vector<MemoryBus*> endpoints_;
  bool draining_{true};
};

/// One endpoint of a MemoryBusHub. Not copyable.
class MemoryBus final : public Bus {
 public:
  ~MemoryBus() override;
  const std::string& name() const override { return hub_->name(); }
  SendResult Send(const Frame& frame) override;
  std::size_t Flush() override;
  std::size_t Receive(std::span<Frame> out) override;
  bool WaitReadable(std::int64_t timeout_ns) override;
  BusStats stats() const override;
  BusState state() const override;

 private:
  friend class MemoryBusHub;
  MemoryBus(std::shared_ptr<MemoryBusHub> hub, const MemoryBusHub::EndpointOptions& options);
  void Accept(const Frame& frame);  // called with the hub's mutex held

  std::shared_ptr<MemoryBusHub> hub_;
  MemoryBusHub::EndpointOptions options_;
  TxQueue tx_queue_;
  mutable std::mutex mutex_;
  std::condition_variable readable_;
  std::deque<Frame> received_;
  BusStats stats_{};
  BusState state_{};
};

}  // namespace cubreach::socketcan
