#include "core/log.h"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace cubreach::log {
namespace {

TEST(Log, AsyncLoggerWritesToTheConfiguredFileAndNeverBlocksOnOverflow) {
  const auto file = std::filesystem::temp_directory_path() /
                    ("cubreach-log-" + std::to_string(::getpid()) + ".txt");
  std::filesystem::remove(file);
  LoggingConfig config;
  config.console = false;
  config.file = file.string();
  config.queue_size = 16;
  log::Setup(config);
  spdlog::info("first message {}", 1);

  // Far more messages than the queue holds: producers must not wait for the writer.
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 200'000; ++i) spdlog::info("flood {}", i);
  const auto elapsed = std::chrono::steady_clock::now() - start;
  const std::size_t dropped = DroppedMessages();
  Shutdown();

  EXPECT_GT(dropped, 0u) << "a 16-message queue cannot hold 200000 messages";
  EXPECT_LT(std::chrono::duration<double>(elapsed).count(), 30.0);
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  // The oldest messages are the ones dropped: the newest always reaches the file.
  EXPECT_NE(text.str().find("flood 199999"), std::string::npos);
  std::filesystem::remove(file);
}

TEST(Log, LevelFromConfigFiltersMessages) {
  const auto file = std::filesystem::temp_directory_path() /
                    ("cubreach-log-level-" + std::to_string(::getpid()) + ".txt");
  std::filesystem::remove(file);
  const LoggingConfig config = config::LoadString<LoggingConfig>(
      "level: warn\nconsole: false\nfile: " + file.string() + "\n", "logging.yaml");
  log::Setup(config);
  spdlog::info("hidden info");
  spdlog::warn("shown warning");
  Shutdown();
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str().find("hidden info"), std::string::npos);
  EXPECT_NE(text.str().find("shown warning"), std::string::npos);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace cubreach::log
