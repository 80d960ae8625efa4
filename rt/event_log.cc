#include "rt/event_log.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "rt/clock.h"

namespace cubreach::rt {

std::int64_t EventLog::Now() { return MonotonicNanos(); }

namespace {
spdlog::level::level_enum ToSpdlog(log::Level level) {
  return static_cast<spdlog::level::level_enum>(static_cast<int>(level));
}

std::string Format(const Event& e) {
  try {
    switch (e.num_args) {
      case 0: return e.format;
      case 1: return fmt::format(fmt::runtime(e.format), e.args[0]);
      case 2: return fmt::format(fmt::runtime(e.format), e.args[0], e.args[1]);
      case 3: return fmt::format(fmt::runtime(e.format), e.args[0], e.args[1], e.args[2]);
      default:
        return fmt::format(fmt::runtime(e.format), e.args[0], e.args[1], e.args[2], e.args[3]);
    }
  } catch (const fmt::format_error&) {
    return std::string("(bad event format) ") + e.format;
  }
}
}  // namespace

std::size_t EventLog::Drain() {
  std::size_t n = 0;
  Event event;
  while (ring_.TryPop(&event)) {
    spdlog::log(ToSpdlog(event.level), "[rt] {}", Format(event));
    ++n;
  }
  return n;
}

}  // namespace cubreach::rt
