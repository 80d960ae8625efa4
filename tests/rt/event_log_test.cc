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

// Names (an enumerator's, a group's) are copied into the event when it is posted, so that
// the text logged is the one posted even when the source changed or is gone.
TEST(EventLog, NamesAreCopiedAtPostAndFormattedAtDrain) {
  std::ostringstream out;
  auto logger = std::make_shared<spdlog::logger>(
      "test", std::make_shared<spdlog::sinks::ostream_sink_mt>(out));
  logger->set_pattern("%v");
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);

  static EventLog events;
  std::string name = "right_arm";
  EXPECT_TRUE(events.Post(log::Level::kError, "fault at cycle {}: {} joint {} ({}): {}", 7,
                          std::string_view(name), 3, "r_elbow", "silent"));
  name = "overwritten";
  EXPECT_EQ(events.Drain(), 1u);
  EXPECT_EQ(out.str(), "[rt] fault at cycle 7: right_arm joint 3 (r_elbow): silent\n");

  spdlog::set_default_logger(previous);
}

TEST(EventLog, ALongNameIsCutNotOverflowed) {
  Event event;
  event.format = "{} {} {}";
  event.num_args = 3;
  const std::string long_name(300, 'x');
  event.SetText(0, "head");
  event.SetText(1, long_name);
  event.SetText(2, "tail");
  const std::string text = EventLog::Format(event);
  EXPECT_EQ(text, "head " + std::string(Event::kTextCapacity - 4, 'x') + " ");
}

}  // namespace
}  // namespace cubreach::rt
