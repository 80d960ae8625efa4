#pragma once

/// @file
/// Process-wide logging set-up: spdlog with an asynchronous logger whose queue never blocks a
/// producer (the oldest message is dropped and counted when it is full). Code logs through
/// spdlog's default logger (`spdlog::info(...)`); the real-time thread never formats a log
/// message itself, it posts events through rt::EventLog instead.

#include <cstddef>
#include <string>

#include "core/config_schema.h"

namespace cubreach::log {

enum class Level { kTrace, kDebug, kInfo, kWarn, kError, kCritical, kOff };

struct LoggingConfig {
  Level level{Level::kInfo};
  bool console{true};          ///< coloured text on stderr
  std::string file{};          ///< also append to this file when not empty
  bool journald{false};        ///< also send to the systemd journal
  std::size_t queue_size{8192};  ///< messages held by the async queue before dropping
};

/// Replaces the default logger by an asynchronous one configured by `config`.
/// Safe to call again (e.g. after a config reload).
void Setup(const LoggingConfig& config);

/// Messages dropped because the async queue was full, since Setup.
std::size_t DroppedMessages();

/// Flushes and stops the asynchronous logger (call before exit).
void Shutdown();

}  // namespace cubreach::log

namespace cubreach::config {
template <>
struct EnumNames<log::Level> {
  static constexpr std::array<std::pair<log::Level, std::string_view>, 7> kNames{{
      {log::Level::kTrace, "trace"},
      {log::Level::kDebug, "debug"},
      {log::Level::kInfo, "info"},
      {log::Level::kWarn, "warn"},
      {log::Level::kError, "error"},
      {log::Level::kCritical, "critical"},
      {log::Level::kOff, "off"},
  }};
};
template <>
struct Schema<log::LoggingConfig> {
  static void Describe(Fields<log::LoggingConfig>* f);
};
}  // namespace cubreach::config
