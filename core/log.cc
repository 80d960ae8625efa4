#include "core/log.h"

#include <memory>
#include <vector>

#include <spdlog/async.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>

namespace cubreach::log {

namespace {
spdlog::level::level_enum ToSpdlog(Level level) {
  switch (level) {
    case Level::kTrace: return spdlog::level::trace;
    case Level::kDebug: return spdlog::level::debug;
    case Level::kInfo: return spdlog::level::info;
    case Level::kWarn: return spdlog::level::warn;
    case Level::kError: return spdlog::level::err;
    case Level::kCritical: return spdlog::level::critical;
    case Level::kOff: return spdlog::level::off;
  }
  return spdlog::level::info;
}
}  // namespace

void Setup(const LoggingConfig& config) {
  std::vector<spdlog::sink_ptr> sinks;
  if (config.console) sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  if (!config.file.empty()) {
    sinks.push_back(std::make_shared<spdlog::sinks::basic_file_sink_mt>(config.file));
  }
  if (config.journald) sinks.push_back(std::make_shared<spdlog::sinks::systemd_sink_mt>());

  spdlog::drop_all();
  spdlog::init_thread_pool(config.queue_size, 1);
  auto logger = std::make_shared<spdlog::async_logger>(
      "cubreach", sinks.begin(), sinks.end(), spdlog::thread_pool(),
      spdlog::async_overflow_policy::overrun_oldest);
  logger->set_level(ToSpdlog(config.level));
  logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ %v");
  logger->flush_on(spdlog::level::warn);
  spdlog::set_default_logger(logger);
}

std::size_t DroppedMessages() {
  auto pool = spdlog::thread_pool();
  return pool ? pool->overrun_counter() : 0;
}

void Shutdown() {
  if (auto logger = spdlog::default_logger()) logger->flush();
  spdlog::shutdown();
}

}  // namespace cubreach::log

namespace cubreach::config {
void Schema<log::LoggingConfig>::Describe(Fields<log::LoggingConfig>* f) {
  f->Add("level", &log::LoggingConfig::level, "Lowest level written");
  f->Add("console", &log::LoggingConfig::console, "Write coloured text to standard error");
  f->Add("file", &log::LoggingConfig::file, "Also append to this file (empty: no file)");
  f->Add("journald", &log::LoggingConfig::journald, "Also write to the systemd journal");
  f->Add("queue_size", &log::LoggingConfig::queue_size,
         "Messages the asynchronous queue holds before it drops the oldest",
         Range<std::size_t>{16, 1u << 20});
}
}  // namespace cubreach::config
