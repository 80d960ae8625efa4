#pragma once

/// @file
/// Log events from the real-time thread without formatting there: the loop posts a fixed
/// format literal and up to six arguments into a lock-free ring; a non-real-time thread
/// formats and writes them through spdlog. An argument is a number, or a name (anything that
/// converts to std::string_view: an enumerator's Name, a group's name), which is copied into
/// the event's fixed text buffer, cut where it is full.

#include <array>
#include <cstdint>
#include <string_view>
#include <type_traits>

#include "core/log.h"
#include "rt/spsc_ring.h"

namespace cubreach::rt {

struct Event {
  static constexpr std::size_t kMaxArgs = 6;
  /// For all of an event's names together.
  static constexpr std::size_t kTextCapacity = 160;

  std::int64_t time_ns{0};
  log::Level level{log::Level::kInfo};
  const char* format{nullptr};  ///< a string literal with {} placeholders for the arguments
  std::array<double, kMaxArgs> args{};
  std::uint8_t num_args{0};
  std::uint8_t text_args{0};  ///< bit i: argument i is text_[begin, begin + size)
  std::array<std::uint8_t, kMaxArgs> text_begin{};
  std::array<std::uint8_t, kMaxArgs> text_size{};
  std::array<char, kTextCapacity> text{};

  bool is_text(std::size_t i) const { return ((text_args >> i) & 1u) != 0; }
  std::string_view text_arg(std::size_t i) const {
    return {text.data() + text_begin[i], text_size[i]};
  }
  /// Real-time safe: copies what fits.
  void SetText(std::size_t i, std::string_view name) noexcept {
    std::size_t used = 0;
    for (std::size_t k = 0; k < i; ++k) used += is_text(k) ? text_size[k] : 0;
    const std::size_t n = name.size() < kTextCapacity - used ? name.size() : kTextCapacity - used;
    for (std::size_t k = 0; k < n; ++k) text[used + k] = name[k];
    text_begin[i] = static_cast<std::uint8_t>(used);
    text_size[i] = static_cast<std::uint8_t>(n);
    text_args = static_cast<std::uint8_t>(text_args | (1u << i));
  }
};
static_assert(Event::kTextCapacity <= 255, "text offsets are bytes");

class EventLog {
 public:
  /// Real-time side (one thread). `format` must be a string literal (it is kept by pointer);
  /// names are copied. Returns false, and counts a drop, when the ring is full.
  template <typename... Args>
  bool Post(log::Level level, const char* format, const Args&... args) {
    static_assert(sizeof...(Args) <= Event::kMaxArgs, "at most six arguments per event");
    Event event;
    event.time_ns = Now();
    event.level = level;
    event.format = format;
    event.num_args = static_cast<std::uint8_t>(sizeof...(Args));
    std::size_t i = 0;
    (Set(&event, i++, args), ...);
    return ring_.TryPush(event);
  }

  /// Non-real-time side (one thread): formats and logs every queued event. Returns how many.
  std::size_t Drain();
  std::size_t dropped() const { return ring_.dropped(); }

  /// The event's text, as Drain logs it (without the "[rt] " prefix).
  static std::string Format(const Event& event);

 private:
  template <typename T>
  static void Set(Event* event, std::size_t i, const T& arg) noexcept {
    if constexpr (std::is_convertible_v<const T&, std::string_view>) {
      event->SetText(i, std::string_view(arg));
    } else {
      static_assert(std::is_arithmetic_v<T>, "a number or a name (not an enum: post its Name)");
      event->args[i] = static_cast<double>(arg);
    }
  }

  static std::int64_t Now();
  SpscRing<Event, 1024> ring_;
};

}  // namespace cubreach::rt
