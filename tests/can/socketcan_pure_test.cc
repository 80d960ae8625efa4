// SocketCAN pieces that need no kernel: error-frame decoding, the TX queue, filter semantics,
// and candump's log format.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "drivers/socketcan/candump_log.h"
#include "drivers/socketcan/error_frame.h"
#include "drivers/socketcan/memory_bus.h"
#include "drivers/socketcan/raw_socket.h"
#include "drivers/socketcan/tx_queue.h"

namespace cubreach::socketcan {
namespace {

Frame ErrorFrame(std::uint32_t classes, std::array<std::uint8_t, 8> data) {
  Frame f;
  f.id = kErrorFlag | classes;
  f.len = 8;
  f.data = data;
  return f;
}

TEST(ErrorFrames, DecodesClassesAndDetails) {
  const ErrorFrameInfo info = DecodeErrorFrame(
      ErrorFrame(error_class::kController | error_class::kCounters | error_class::kLostArbitration,
                 {7, controller_problem::kTxPassive, 0, 0, 0, 0, 130, 4}));
  EXPECT_TRUE(info.has(error_class::kController));
  EXPECT_TRUE(info.has(error_class::kLostArbitration));
  EXPECT_FALSE(info.has(error_class::kBusOff));
  EXPECT_EQ(info.arbitration_bit, 7);
  EXPECT_EQ(info.controller, controller_problem::kTxPassive);
  EXPECT_TRUE(info.counters_valid);
  EXPECT_EQ(info.tx_error_count, 130);
  EXPECT_EQ(info.rx_error_count, 4);
  const std::string text = DescribeErrorFrame(info);
  EXPECT_NE(text.find("TX passive"), std::string::npos) << text;
  EXPECT_NE(text.find("lost arbitration at bit 7"), std::string::npos) << text;
  EXPECT_NE(text.find("TX 130 RX 4"), std::string::npos) << text;
}

TEST(ErrorFrames, EncodeIsTheInverseOfDecode) {
  ErrorFrameInfo in;
  in.classes = error_class::kBusOff | error_class::kProtocol;
  in.protocol_type = 0x10;
  in.protocol_location = 0x03;
  in.counters_valid = true;
  in.tx_error_count = 255;
  const ErrorFrameInfo out = DecodeErrorFrame(EncodeErrorFrame(in));
  EXPECT_EQ(out.classes, in.classes | error_class::kCounters);
  EXPECT_EQ(out.protocol_type, 0x10);
  EXPECT_EQ(out.protocol_location, 0x03);
  EXPECT_EQ(out.tx_error_count, 255);
}

TEST(ErrorFrames, StateFollowsWarningPassiveBusOffAndRestart) {
  BusState state;
  BusStats stats;
  auto apply = [&](std::uint32_t classes, std::uint8_t controller, std::int64_t t) {
    ApplyErrorFrame(DecodeErrorFrame(ErrorFrame(classes, {0, controller, 0, 0, 0, 0, 0, 0})), t,
                    &state, &stats);
  };
  apply(error_class::kController, controller_problem::kRxWarning, 1);
  EXPECT_EQ(state.controller, ControllerState::kWarning);
  apply(error_class::kController, controller_problem::kTxPassive, 2);
  EXPECT_EQ(state.controller, ControllerState::kPassive);
  apply(error_class::kBusOff, 0, 3);
  EXPECT_EQ(state.controller, ControllerState::kBusOff);
  EXPECT_EQ(state.changed_ns, 3);
  apply(error_class::kController, controller_problem::kRxWarning, 4);  // still off the bus
  EXPECT_EQ(state.controller, ControllerState::kBusOff);
  apply(error_class::kRestarted, 0, 5);
  EXPECT_EQ(state.controller, ControllerState::kActive);
  apply(error_class::kController, controller_problem::kRxOverflow, 6);
  EXPECT_EQ(stats.rx_error_frames, 6u);
  EXPECT_EQ(stats.bus_off, 1u);
  EXPECT_EQ(stats.error_passive, 1u);
  EXPECT_EQ(stats.error_warning, 2u);
  EXPECT_EQ(stats.restarts, 1u);
  EXPECT_EQ(stats.controller_problems, 4u);
  EXPECT_EQ(stats.rx_controller_overflows, 1u);
}

TEST(TxQueueTest, DropsTheOldestWhenFull) {
  TxQueue q(3);
  Frame f;
  for (std::uint32_t id = 1; id <= 5; ++id) {
    f.id = id;
    EXPECT_EQ(q.Push(f), id <= 3) << id;
  }
  EXPECT_EQ(q.size(), 3u);
  EXPECT_EQ(q.dropped(), 2u);
  EXPECT_EQ(q.high_water(), 3u);
  for (std::uint32_t id = 3; id <= 5; ++id) {
    ASSERT_FALSE(q.empty());
    EXPECT_EQ(q.front().id, id);
    q.Pop();
  }
  EXPECT_TRUE(q.empty());
}

TEST(Filters, MatchLikeTheKernel) {
  Frame f;
  f.id = 0x123;
  EXPECT_TRUE(PassesFilters(f, {}));
  EXPECT_TRUE(PassesFilters(f, {{0x100, 0x700, false}}));
  EXPECT_FALSE(PassesFilters(f, {{0x200, 0x700, false}}));
  EXPECT_TRUE(PassesFilters(f, {{0x200, 0x700, false}, {0x123, 0x7FF, false}}));
  EXPECT_FALSE(PassesFilters(f, {{0x123, 0x7FF, true}}));
  EXPECT_TRUE(PassesFilters(f, {{0x124, 0x7FF, true}}));
}

TEST(MemoryBusTest, DeliversToOthersCountsOverflowsAndQueuesWhenNotDraining) {
  auto hub = std::make_shared<MemoryBusHub>("mem0");
  auto a = hub->Connect();
  MemoryBusHub::EndpointOptions small;
  small.receive_queue_frames = 2;
  small.tx_queue_frames = 2;
  auto b = hub->Connect(small);
  Frame f;
  f.id = 0x111;
  f.len = 1;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(a->Send(f), SendResult::kSent);
  std::array<Frame, 8> out;
  EXPECT_EQ(b->Receive(out), 2u);
  EXPECT_GT(out[0].stamp_ns, 0);
  EXPECT_EQ(b->stats().rx_overflow_drops, 1u);
  EXPECT_EQ(a->Receive(out), 0u) << "own messages are not received";
  hub->SetDraining(false);
  EXPECT_EQ(b->Send(f), SendResult::kQueued);
  EXPECT_EQ(b->Send(f), SendResult::kQueued);
  EXPECT_EQ(b->Send(f), SendResult::kDropped);
  EXPECT_EQ(b->stats().tx_dropped, 1u);
  EXPECT_EQ(b->stats().tx_queue_depth, 2u);
  hub->SetDraining(true);
  EXPECT_EQ(b->Flush(), 2u);
  EXPECT_EQ(a->Receive(out), 2u);
}

TEST(CandumpLog, FormatsLikeCandump) {
  Frame f;
  f.id = 0x044;
  f.len = 5;
  f.data = {0x2A, 0x36, 0x6C, 0x2B, 0xBA};
  f.stamp_ns = 1436509052'249713000;
  EXPECT_EQ(FormatCandumpLine(f, "vcan0"), "(1436509052.249713) vcan0 044#2A366C2BBA");
  f.stamp_ns = 1'000'002'999;  // padded seconds, truncated microseconds
  f.len = 0;
  EXPECT_EQ(FormatCandumpLine(f, "can1"), "(0000000001.000002) can1 044#");
  f.id = 0x12345678 | kExtendedFlag;
  f.len = 1;
  f.data[0] = 0x01;
  EXPECT_EQ(FormatCandumpLine(f, "can1"), "(0000000001.000002) can1 12345678#01");
  f.id = 0x123 | kRemoteFlag;
  f.len = 0;
  EXPECT_EQ(FormatCandumpLine(f, "can1"), "(0000000001.000002) can1 123#R");
  f.id = kErrorFlag | 0x40;
  f.len = 8;
  f.data = {};
  EXPECT_EQ(FormatCandumpLine(f, "can1"), "(0000000001.000002) can1 20000040#0000000000000000");
}

TEST(CandumpLog, ParsesWhatItFormats) {
  const char* lines[] = {
      "(1436509052.249713) vcan0 044#2A366C2BBA",
      "(0000000001.000002) can1 12345678#01",
      "(0000000001.000002) can1 123#R",
      "(0000000001.000002) can1 123#R3",
      "(0000000001.000002) can1 20000040#0000000000000000",
      "(1.5) vcan0 7FF#",
  };
  for (const char* line : lines) {
    std::string error;
    const auto parsed = ParseCandumpLine(line, &error);
    ASSERT_TRUE(parsed.has_value()) << line << ": " << error;
    EXPECT_EQ(FormatCandumpLine(parsed->frame, parsed->iface),
              std::string(line) == "(1.5) vcan0 7FF#" ? "(0000000001.500000) vcan0 7FF#" : line);
  }
  std::string error;
  const auto err = ParseCandumpLine("(0000000001.000002) can1 20000040#0000000000000000", &error);
  ASSERT_TRUE(err);
  EXPECT_TRUE(err->frame.error());
  EXPECT_FALSE(err->frame.extended()) << "an error frame's 8 digits are not an extended id";
  const auto eff = ParseCandumpLine("(1.0) can1 00000123#", &error);
  ASSERT_TRUE(eff);
  EXPECT_TRUE(eff->frame.extended());
  EXPECT_EQ(eff->frame.raw_id(), 0x123u);
}

TEST(CandumpLog, ReportsTheColumnOfTheFirstProblem) {
  struct Bad {
    const char* line;
    const char* message;
  };
  const Bad bad[] = {
      {"1436509052.249713) vcan0 044#", "column 1: expected '('"},
      {"(1436509052,249713) vcan0 044#", "column 12: expected '.'"},
      {"(1436509052.249713) vcan0 44#00", "column 27: expected a 3-digit"},
      {"(1436509052.249713) vcan0 04G#00", "column 29: 'G' is not a hex digit"},
      {"(1436509052.249713) vcan0 044#0", "column 31: odd number of hex digits"},
      {"(1436509052.249713) vcan0 044#000102030405060708", "column 47: more than 8 data bytes"},
      {"(1436509052.249713) vcan0 800#", "column 27: standard identifier above 7FF"},
      {"(1436509052.249713) vcan0", "expected a space and the frame"},
  };
  for (const Bad& b : bad) {
    std::string error;
    EXPECT_FALSE(ParseCandumpLine(b.line, &error).has_value()) << b.line;
    EXPECT_NE(error.find(b.message), std::string::npos) << b.line << " -> " << error;
  }
}

TEST(CandumpLog, ReadNamesFileLineAndColumn) {
  const auto path = std::filesystem::temp_directory_path() / "cubreach_candump_test.log";
  {
    std::ofstream out(path);
    out << "# a comment\n\n(1.000000) vcan0 111#0001020304050607\n(1.1) vcan0 12#00\n";
  }
  try {
    ReadCandumpLog(path);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string() + ":4:13: expected a 3-digit"), std::string::npos)
        << e.what();
  }
  {
    std::ofstream out(path);
    out << "(1.000000) vcan0 111#0001020304050607\n(1.005000) vcan1 112#\n";
  }
  const auto frames = ReadCandumpLog(path);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].iface, "vcan1");
  EXPECT_EQ(frames[1].frame.stamp_ns, 1'005'000'000);
  std::filesystem::remove(path);
  EXPECT_THROW(ReadCandumpLog(path), std::runtime_error);
}

}  // namespace
}  // namespace cubreach::socketcan
