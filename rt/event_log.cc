#include "rt/event_log.h"

#include <fmt/args.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "rt/clock.h"

namespace cubreach::rt {

std::int64_t EventLog::Now() { return MonotonicNanos(); }

namespace {
spdlog::level::level_enum ToSpdlog(log::Level level) {
  return static_cast<spdlog::level::level_enum>(static_cast<int>(level));
}
}  // namespace

std::string EventLog::Format(const Event& e) {
  try {
    fmt::dynamic_format_arg_store<fmt::format_context> store;
    for (std::size_t i = 0; i < e.num_args && i < Event::kMaxArgs; ++i) {
      if (e.is_text(i)) {
        store.push_back(std::string(e.text_arg(i)));
      } else {
        store.push_back(e.args[i]);
      }
    }
    return fmt::vformat(e.format, store);
  } catch (const fmt::format_error&) {
    return std::string("(bad event format) ") + e.format;
  }
}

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
