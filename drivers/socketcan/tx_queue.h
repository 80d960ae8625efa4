#pragma once

/// @file
/// The bounded queue a CAN endpoint keeps frames in while the kernel does not take them
/// (ENOBUFS/EAGAIN), so that a send never blocks the real-time thread. Sized once; when it is
/// full the oldest frame is dropped (for streamed set-points the newest value is the useful one)
/// and the drop is counted.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "drivers/socketcan/frame.h"

namespace cubreach::socketcan {

/// Single-threaded (the endpoint's owner). Not copyable.
class TxQueue {
 public:
  /// Allocates room for `capacity` frames (≥ 1); nothing allocates afterwards.
  explicit TxQueue(std::size_t capacity) : slots_(capacity < 1 ? 1 : capacity) {}
  TxQueue(const TxQueue&) = delete;
  TxQueue& operator=(const TxQueue&) = delete;

  /// Appends `frame`; returns false when that dropped the oldest frame to make room.
  bool Push(const Frame& frame) {
    bool kept_all = true;
    if (size_ == slots_.size()) {
      head_ = (head_ + 1) % slots_.size();
      --size_;
      ++dropped_;
      kept_all = false;
    }
    slots_[(head_ + size_) % slots_.size()] = frame;
    ++size_;
    if (size_ > high_water_) high_water_ = size_;
    return kept_all;
  }
  /// The oldest frame (queue not empty).
  const Frame& front() const { return slots_[head_]; }
  void Pop() {
    head_ = (head_ + 1) % slots_.size();
    --size_;
  }
  bool empty() const { return size_ == 0; }
  std::size_t size() const { return size_; }
  std::size_t capacity() const { return slots_.size(); }
  std::uint64_t dropped() const { return dropped_; }
  std::size_t high_water() const { return high_water_; }

 private:
  std::vector<Frame> slots_;
  std::size_t head_{0};
  std::size_t size_{0};
  std::size_t high_water_{0};
  std::uint64_t dropped_{0};
};

}  // namespace cubreach::socketcan
