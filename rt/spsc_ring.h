#pragma once

/// @file
/// A bounded, lock-free, single-producer/single-consumer ring of trivially copyable values,
/// for data crossing into or out of the real-time loop. Neither side ever blocks or allocates.

#include <array>
#include <atomic>
#include <cstddef>
#include <new>
#include <optional>
#include <type_traits>

namespace cubreach::rt {

/// Exactly one thread may call TryPush and exactly one (possibly another) TryPop.
/// Holds up to Capacity − 1 values; Capacity must be a power of two.
template <typename T, std::size_t Capacity>
class SpscRing {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0,
                "Capacity must be a power of two");
  static_assert(std::is_trivially_copyable_v<T>, "values are copied without constructors");

 public:
  SpscRing() = default;
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  /// Appends `value`; returns false (and counts a drop) when the ring is full.
  bool TryPush(const T& value) {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    const std::size_t next = (head + 1) & kMask;
    if (next == tail_cache_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (next == tail_cache_) {
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head] = value;
    head_.store(next, std::memory_order_release);
    return true;
  }

  /// Removes the oldest value into `*out`; returns false when empty.
  bool TryPop(T* out) {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    *out = slots_[tail];
    tail_.store((tail + 1) & kMask, std::memory_order_release);
    return true;
  }

  /// Values currently queued (approximate while the other side runs).
  std::size_t size() const {
    const std::size_t head = head_.load(std::memory_order_acquire);
    const std::size_t tail = tail_.load(std::memory_order_acquire);
    return (head - tail) & kMask;
  }
  static constexpr std::size_t capacity() { return Capacity - 1; }
  /// Pushes refused because the ring was full.
  std::size_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::size_t kMask = Capacity - 1;
  static constexpr std::size_t kLine = 64;

  // Producer side and consumer side on separate cache lines.
  alignas(kLine) std::atomic<std::size_t> head_{0};
  std::size_t tail_cache_{0};  // producer's last view of tail_
  std::atomic<std::size_t> dropped_{0};
  alignas(kLine) std::atomic<std::size_t> tail_{0};
  std::size_t head_cache_{0};  // consumer's last view of head_
  alignas(kLine) std::array<T, Capacity> slots_{};
};

}  // namespace cubreach::rt
