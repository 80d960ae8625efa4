#pragma once

/// @file
/// A lock-free triple buffer: one writer publishes whole values, one reader always gets the
/// latest complete one. Neither side blocks; the writer may overwrite values never read.

#include <array>
#include <atomic>
#include <cstdint>
#include <utility>

namespace cubreach::rt {

/// T may be any default-constructible type (e.g. a struct of fixed-size arrays, or one with
/// vectors sized once before the loop starts: the buffers are reused, never reallocated by
/// the exchange itself).
template <typename T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  /// Starts all three buffers as copies of `initial` (pre-sizes any containers inside).
  explicit TripleBuffer(const T& initial) : buffers_{initial, initial, initial} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  /// Writer: the buffer to fill next. Valid until Publish().
  T& write_buffer() { return buffers_[write_index_]; }

  /// Writer: makes the write buffer the latest value.
  void Publish() {
    const std::uint8_t previous =
        middle_.exchange(static_cast<std::uint8_t>(write_index_ | kFreshBit), std::memory_order_acq_rel);
    write_index_ = previous & kIndexMask;
  }

  /// Writer: copies `value` and publishes it.
  void Write(const T& value) {
    write_buffer() = value;
    Publish();
  }

  /// Reader: fetches the latest published value if there is one newer than the last read.
  /// Returns true when `read_buffer()` changed.
  bool Update() {
    if ((middle_.load(std::memory_order_relaxed) & kFreshBit) == 0) return false;
    const std::uint8_t previous = middle_.exchange(read_index_, std::memory_order_acq_rel);
    read_index_ = previous & kIndexMask;
    return true;
  }

  /// Reader: the latest value fetched by Update() (a default value before the first one).
  const T& read_buffer() const { return buffers_[read_index_]; }

 private:
  static constexpr std::uint8_t kFreshBit = 0x4;
  static constexpr std::uint8_t kIndexMask = 0x3;

  std::array<T, 3> buffers_{};
  std::uint8_t write_index_{0};          // owned by the writer
  std::atomic<std::uint8_t> middle_{1};  // index of the spare buffer, plus "fresh" bit
  std::uint8_t read_index_{2};           // owned by the reader
};

}  // namespace cubreach::rt
