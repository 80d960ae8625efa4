#include "ros2/messages.h"

#include <limits>

namespace cubreach::ros2 {

Time TimeFromNanos(std::int64_t ns) {
  constexpr std::int64_t kNanosPerSecond = 1'000'000'000;
  std::int64_t sec = ns / kNanosPerSecond;
  std::int64_t nanosec = ns % kNanosPerSecond;
  if (nanosec < 0) {
    nanosec += kNanosPerSecond;
    --sec;
  }
  if (sec > std::numeric_limits<std::int32_t>::max()) {
    return Time{std::numeric_limits<std::int32_t>::max(), 999'999'999};
  }
  if (sec < std::numeric_limits<std::int32_t>::min()) {
    return Time{std::numeric_limits<std::int32_t>::min(), 0};
  }
  return Time{static_cast<std::int32_t>(sec), static_cast<std::uint32_t>(nanosec)};
}

std::int64_t NanosOf(const Time& t) {
  return std::int64_t{t.sec} * 1'000'000'000 + std::int64_t{t.nanosec};
}

}  // namespace cubreach::ros2
