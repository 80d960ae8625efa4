#pragma once

/// @file
/// Log events from the real-time thread without formatting there: the loop posts a fixed
/// format literal and up to four numbers into a lock-free ring; a non-real-time thread
/// formats and writes them through spdlog.

#include <array>
#include <cstdint>

#include "core/log.h"
#include "rt/spsc_ring.h"

namespace cubreach::rt {

struct Event {
  std::int64_t time_ns{0};
  log::Level level{log::Level::kInfo};
  const char* format{nullptr};  ///< a string literal with {} placeholders for the numbers
  std::array<double, 4> args{};
  std::uint8_t num_args{0};
};

class EventLog {
 public:
  /// Real-time side (one thread). `format` must be a string literal (it is kept by pointer).
  /// Returns false, and counts a drop, when the ring is full.
  template <typename... Numbers>
  bool Post(log::Level level, const char* format, Numbers... numbers) {
    static_assert(sizeof...(Numbers) <= 4, "at most four numbers per event");
    Event event;
    event.time_ns = Now();
    event.level = level;
    event.format = format;
    event.num_args = static_cast<std::uint8_t>(sizeof...(Numbers));
    std::size_t i = 0;
    ((event.args[i++] = static_cast<double>(numbers)), ...);
    return ring_.TryPush(event);
  }

  /// Non-real-time side (one thread): formats and logs every queued event. Returns how many.
  std::size_t Drain();
  std::size_t dropped() const { return ring_.dropped(); }

 private:
  static std::int64_t Now();
  SpscRing<Event, 1024> ring_;
};

}  // namespace cubreach::rt
