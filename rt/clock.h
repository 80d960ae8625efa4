#pragma once

/// @file
/// CLOCK_MONOTONIC in integer nanoseconds, the time base of the control loop (and
/// CLOCK_REALTIME, the CAN frames').

#include <time.h>

#include <cstdint>

namespace cubreach::rt {

constexpr std::int64_t kNanosPerSecond = 1'000'000'000;

inline std::int64_t ToNanos(const timespec& t) {
  return static_cast<std::int64_t>(t.tv_sec) * kNanosPerSecond + t.tv_nsec;
}

inline timespec ToTimespec(std::int64_t nanos) {
  timespec t{};
  t.tv_sec = static_cast<time_t>(nanos / kNanosPerSecond);
  t.tv_nsec = static_cast<long>(nanos % kNanosPerSecond);
  if (t.tv_nsec < 0) {  // keep tv_nsec in [0, 1e9)
    t.tv_nsec += kNanosPerSecond;
    t.tv_sec -= 1;
  }
  return t;
}

/// Now on CLOCK_MONOTONIC [ns].
inline std::int64_t MonotonicNanos() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return ToNanos(t);
}

/// Now on CLOCK_REALTIME [ns]: the clock the kernel stamps received CAN frames with.
inline std::int64_t RealtimeNanos() {
  timespec t{};
  clock_gettime(CLOCK_REALTIME, &t);
  return ToNanos(t);
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC [ns], read once per process (the first call; make it
/// before the loop starts). A cycle's wall-clock stamp is its monotonic deadline plus this,
/// so that every consumer (the DDS publisher, the MCAP recording) stamps a cycle alike even
/// if the wall clock is stepped later.
inline std::int64_t RealtimeOffsetNanos() {
  static const std::int64_t offset = RealtimeNanos() - MonotonicNanos();
  return offset;
}

}  // namespace cubreach::rt
