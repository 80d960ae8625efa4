#include "drivers/socketcan/memory_bus.h"

#include <algorithm>
#include <chrono>

#include "drivers/socketcan/error_frame.h"
#include "rt/clock.h"

namespace cubreach::socketcan {

std::unique_ptr<MemoryBus> MemoryBusHub::Connect(const EndpointOptions& options) {
  std::unique_ptr<MemoryBus> endpoint(new MemoryBus(shared_from_this(), options));
  std::lock_guard lock(mutex_);
  endpoints_.push_back(endpoint.get());
  return endpoint;
}

void MemoryBusHub::SetDraining(bool draining) {
  std::lock_guard lock(mutex_);
  draining_ = draining;
}

bool MemoryBusHub::Deliver(const MemoryBus* from, const Frame& frame) {
  std::lock_guard lock(mutex_);
  if (!draining_) return false;
  Frame stamped = frame;
  stamped.stamp_ns = rt::RealtimeNanos();
  for (MemoryBus* endpoint : endpoints_) {
    if (endpoint != from) endpoint->Accept(stamped);
  }
  return true;
}

void MemoryBusHub::Disconnect(MemoryBus* endpoint) {
  std::lock_guard lock(mutex_);
  endpoints_.erase(std::remove(endpoints_.begin(), endpoints_.end(), endpoint), endpoints_.end());
}

MemoryBus::MemoryBus(std::shared_ptr<MemoryBusHub> hub, const MemoryBusHub::EndpointOptions& options)
    : hub_(std::move(hub)), options_(options), tx_queue_(options.tx_queue_frames) {}

MemoryBus::~MemoryBus() { hub_->Disconnect(this); }

void MemoryBus::Accept(const Frame& frame) {
  if (frame.error() ? !options_.error_frames : !PassesFilters(frame, options_.filters)) return;
  {
    std::lock_guard lock(mutex_);
    if (received_.size() >= options_.receive_queue_frames) {
      ++stats_.rx_overflow_drops;
      return;
    }
    received_.push_back(frame);
  }
  readable_.notify_one();
}

SendResult MemoryBus::Send(const Frame& frame) {
  if (!tx_queue_.empty()) Flush();
  if (tx_queue_.empty() && hub_->Deliver(this, frame)) {
    std::lock_guard lock(mutex_);
    ++stats_.tx_frames;
    return SendResult::kSent;
  }
  std::lock_guard lock(mutex_);
  ++stats_.tx_deferred;
  if (tx_queue_.Push(frame)) return SendResult::kQueued;
  ++stats_.tx_dropped;
  return SendResult::kDropped;
}

std::size_t MemoryBus::Flush() {
  std::size_t done = 0;
  while (!tx_queue_.empty() && hub_->Deliver(this, tx_queue_.front())) {
    tx_queue_.Pop();
    ++done;
    std::lock_guard lock(mutex_);
    ++stats_.tx_frames;
  }
  return done;
}

std::size_t MemoryBus::Receive(std::span<Frame> out) {
  std::lock_guard lock(mutex_);
  std::size_t n = 0;
  while (n < out.size() && !received_.empty()) {
    out[n] = received_.front();
    received_.pop_front();
    CountReceived(out[n], &state_, &stats_);
    ++n;
  }
  return n;
}

bool MemoryBus::WaitReadable(std::int64_t timeout_ns) {
  std::unique_lock lock(mutex_);
  return readable_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                            [this] { return !received_.empty(); });
}

BusStats MemoryBus::stats() const {
  std::lock_guard lock(mutex_);
  BusStats s = stats_;
  s.tx_queue_depth = tx_queue_.size();
  s.tx_queue_high_water = tx_queue_.high_water();
  return s;
}

BusState MemoryBus::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

}  // namespace cubreach::socketcan
