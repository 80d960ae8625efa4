#include "rt/event_log.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <sstream>

namespace cubreach::rt {
namespace {

TEST(EventLog, FormatsOnTheDrainingSideAndCountsDrops) {
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  auto logger = std::make_shared<spdlog::logger>("test", sink);
  logger->set_pattern("%l %v");
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);

  static EventLog events;  // large: keep it off the stack
  EXPECT_TRUE(events.Post(log::Level::kWarn, "overrun at cycle {} ({} periods)", 42, 3));
  EXPECT_TRUE(events.Post(log::Level::kInfo, "plain"));
  EXPECT_EQ(events.Drain(), 2u);
  EXPECT_NE(out.str().find("warning [rt] overrun at cycle 42 (3 periods)"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("info [rt] plain"), std::string::npos);

  for (int i = 0; i < 1100; ++i) events.Post(log::Level::kInfo, "n {}", i);
  EXPECT_EQ(events.dropped(), 1100u - 1023u);
  EXPECT_EQ(events.Drain(), 1023u);

  spdlog::set_default_logger(previous);
}

}  // namespace
}  // namespace cubreach::rt
