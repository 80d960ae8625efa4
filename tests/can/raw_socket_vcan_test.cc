// RawSocket against a real kernel's vcan (run through tests/vcan/run-in-uml.sh, which provides
// vcan0 and vcan1 as root). `SocketErrors.*` also runs on a host without CAN.

#include <gtest/gtest.h>

#include <time.h>

#include <array>
#include <cstdlib>
#include <string>
#include <vector>

#include "drivers/socketcan/error_frame.h"
#include "drivers/socketcan/raw_socket.h"

namespace cubreach::socketcan {
namespace {

std::int64_t RealtimeNanos() {
  timespec t{};
  clock_gettime(CLOCK_REALTIME, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

SocketOptions On(const std::string& iface) {
  SocketOptions o;
  o.interface = iface;
  return o;
}

Frame Data(std::uint32_t id, std::uint8_t len = 2) {
  Frame f;
  f.id = id;
  f.len = len;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(id + i);
  return f;
}

std::vector<Frame> Drain(RawSocket* s, int wait_ms = 50) {
  std::vector<Frame> all;
  std::array<Frame, 64> batch;
  while (s->WaitReadable(wait_ms * 1'000'000LL)) {
    const std::size_t n = s->Receive(batch);
    all.insert(all.end(), batch.begin(), batch.begin() + static_cast<std::ptrdiff_t>(n));
    if (n == 0) break;
  }
  return all;
}

bool Sh(const std::string& command) { return std::system(command.c_str()) == 0; }

// ---- Errors: meaningful on any machine. ------------------------------------------------------

TEST(SocketErrors, AMissingInterfaceOrAKernelWithoutCanSaysWhatToDo) {
  try {
    RawSocket s(On("cubreach-nosuch"));
    FAIL() << "opened an interface that does not exist";
  } catch (const SocketError& e) {
    const std::string what = e.what();
    if (e.kind() == SocketErrorKind::kNoCanSupport) {
      // The development machine: a kernel built without CAN.
      EXPECT_EQ(e.error_number(), EAFNOSUPPORT);
      EXPECT_NE(what.find("this kernel has no SocketCAN"), std::string::npos) << what;
      EXPECT_NE(what.find("tests/vcan/run-in-uml.sh"), std::string::npos) << what;
      EXPECT_NE(what.find("modprobe can_raw vcan"), std::string::npos) << what;
    } else {
      EXPECT_EQ(e.kind(), SocketErrorKind::kNoSuchInterface) << what;
      EXPECT_NE(what.find("no CAN interface 'cubreach-nosuch'"), std::string::npos) << what;
      EXPECT_NE(what.find("scripts/vcan-up.sh cubreach-nosuch"), std::string::npos) << what;
    }
  }
  try {
    RawSocket s(On("an-interface-name-too-long"));
    FAIL();
  } catch (const SocketError& e) {
    EXPECT_EQ(e.kind(), SocketErrorKind::kNoSuchInterface);
    EXPECT_NE(std::string(e.what()).find("not a valid interface name"), std::string::npos);
  }
}

// ---- On vcan. ------------------------------------------------------------------------------

TEST(Vcan, RefusesNonCanAndDownInterfaces) {
  try {
    RawSocket s(On("lo"));
    FAIL() << "bound a CAN socket to the loopback interface";
  } catch (const SocketError& e) {
    EXPECT_EQ(e.kind(), SocketErrorKind::kNotCan) << e.what();
    EXPECT_NE(std::string(e.what()).find("'lo' is not a CAN device"), std::string::npos) << e.what();
  }
  ASSERT_TRUE(Sh("ip link add dev vcan7 type vcan"));
  try {
    RawSocket s(On("vcan7"));
    FAIL() << "opened an interface that is down";
  } catch (const SocketError& e) {
    EXPECT_EQ(e.kind(), SocketErrorKind::kInterfaceDown) << e.what();
    EXPECT_NE(std::string(e.what()).find("ip link set vcan7 up"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(Sh("ip link del dev vcan7"));
}

TEST(Vcan, DeliversFramesWithKernelTimestampsAndCounts) {
  RawSocket tx(On("vcan0"));
  RawSocket rx(On("vcan0"));
  const std::int64_t before = RealtimeNanos();
  for (std::uint32_t id = 0x100; id < 0x10A; ++id) ASSERT_EQ(tx.Send(Data(id, 8)), SendResult::kSent);
  const std::vector<Frame> got = Drain(&rx);
  const std::int64_t after = RealtimeNanos();
  ASSERT_EQ(got.size(), 10u);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_TRUE(SameContents(got[i], Data(0x100 + static_cast<std::uint32_t>(i), 8)));
    EXPECT_GE(got[i].stamp_ns, before);
    EXPECT_LE(got[i].stamp_ns, after);
    if (i > 0) {
      EXPECT_GE(got[i].stamp_ns, got[i - 1].stamp_ns);
    }
  }
  EXPECT_EQ(tx.stats().tx_frames, 10u);
  EXPECT_EQ(rx.stats().rx_frames, 10u);
  EXPECT_EQ(rx.stats().rx_overflow_drops, 0u);
}

TEST(Vcan, OwnMessagesOffLoopbackOn) {
  RawSocket tx(On("vcan0"));
  SocketOptions own = On("vcan0");
  own.receive_own = true;
  RawSocket echo(own);
  RawSocket other(On("vcan0"));
  ASSERT_EQ(tx.Send(Data(0x321)), SendResult::kSent);
  ASSERT_EQ(echo.Send(Data(0x322)), SendResult::kSent);
  EXPECT_EQ(Drain(&tx, 20).size(), 1u) << "tx sees the echo socket's frame, not its own";
  EXPECT_EQ(Drain(&echo, 20).size(), 2u) << "receive_own: its own frame too";
  EXPECT_EQ(Drain(&other, 20).size(), 2u);
}

TEST(Vcan, FiltersSelectTheMotorControlClasses) {
  SocketOptions o = On("vcan0");
  o.filters = {{0x100, 0x700, false}};  // class 1 only
  RawSocket rx(o);
  RawSocket tx(On("vcan0"));
  for (std::uint32_t id : {0x001u, 0x111u, 0x133u, 0x35Au, 0x70Fu}) tx.Send(Data(id));
  const auto got = Drain(&rx);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].id, 0x111u);
  EXPECT_EQ(got[1].id, 0x133u);
}

TEST(Vcan, ErrorFramesAreDecodedIntoTheControllerState) {
  RawSocket injector(On("vcan0"));
  RawSocket rx(On("vcan0"));
  SocketOptions quiet = On("vcan0");
  quiet.error_frames = false;
  RawSocket deaf(quiet);
  ErrorFrameInfo passive;
  passive.classes = error_class::kController;
  passive.controller = controller_problem::kTxPassive;
  passive.counters_valid = true;
  passive.tx_error_count = 140;
  ErrorFrameInfo off;
  off.classes = error_class::kBusOff;
  ASSERT_EQ(injector.Send(EncodeErrorFrame(passive)), SendResult::kSent);
  ASSERT_EQ(injector.Send(EncodeErrorFrame(off)), SendResult::kSent);
  const auto got = Drain(&rx);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_TRUE(got[0].error());
  EXPECT_EQ(rx.state().controller, ControllerState::kBusOff);
  EXPECT_EQ(rx.state().tx_error_count, 140);
  EXPECT_EQ(rx.stats().error_passive, 1u);
  EXPECT_EQ(rx.stats().bus_off, 1u);
  EXPECT_EQ(rx.stats().rx_error_frames, 2u);
  EXPECT_EQ(rx.stats().rx_frames, 0u);
  EXPECT_TRUE(Drain(&deaf, 20).empty()) << "error frames only reach subscribers";
  ErrorFrameInfo restarted;
  restarted.classes = error_class::kRestarted;
  injector.Send(EncodeErrorFrame(restarted));
  Drain(&rx);
  EXPECT_EQ(rx.state().controller, ControllerState::kActive);
}

TEST(Vcan, KernelReceiveOverflowsAreCounted) {
  SocketOptions small = On("vcan1");
  small.receive_buffer_bytes = 4096;  // the kernel doubles it: a handful of frames
  RawSocket rx(small);
  RawSocket tx(On("vcan1"));
  constexpr int kSent = 3000;
  for (int i = 0; i < kSent; ++i) ASSERT_NE(tx.Send(Data(0x200 + (i % 0x100))), SendResult::kError);
  const auto got = Drain(&rx);
  EXPECT_LT(got.size(), static_cast<std::size_t>(kSent));
  // The kernel stamps its drop count on the frames it queues after the drops: send one more
  // to carry it.
  tx.Send(Data(0x7FF));
  const auto last = Drain(&rx);
  EXPECT_EQ(last.size(), 1u);
  EXPECT_GT(rx.stats().rx_overflow_drops, 0u);
  EXPECT_EQ(got.size() + rx.stats().rx_overflow_drops, static_cast<std::size_t>(kSent))
      << "every frame is either received or counted as dropped by the kernel";
}

TEST(Vcan, AFullKernelQueueFillsTheBoundedTxQueueWithoutBlocking) {
  ASSERT_TRUE(Sh("ip link add dev vcan8 type vcan && ip link set vcan8 up"));
  // sch_plug holds every frame until released: after 64 bytes (4 frames) the kernel answers
  // ENOBUFS, as a real controller's queue does when no board acknowledges.
  ASSERT_TRUE(Sh("tc qdisc add dev vcan8 root plug limit 64"));
  SocketOptions o = On("vcan8");
  o.tx_queue_frames = 8;
  RawSocket tx(o);
  RawSocket rx(On("vcan8"));
  std::vector<SendResult> results;
  for (std::uint32_t id = 0; id < 20; ++id) results.push_back(tx.Send(Data(0x100 + id)));
  int sent = 0, queued = 0, dropped = 0;
  for (SendResult r : results) {
    sent += r == SendResult::kSent;
    queued += r == SendResult::kQueued;
    dropped += r == SendResult::kDropped;
  }
  EXPECT_EQ(sent, 4);
  EXPECT_EQ(queued, 8);
  EXPECT_EQ(dropped, 8);
  BusStats s = tx.stats();
  EXPECT_EQ(s.tx_frames, 4u);
  EXPECT_EQ(s.tx_deferred, 16u);
  EXPECT_EQ(s.tx_dropped, 8u);
  EXPECT_EQ(s.tx_queue_depth, 8u);
  EXPECT_EQ(tx.Flush(), 0u) << "still plugged";
  ASSERT_TRUE(Sh("tc qdisc change dev vcan8 root plug release_indefinite"));
  EXPECT_EQ(tx.Flush(), 8u);
  EXPECT_EQ(tx.stats().tx_queue_depth, 0u);
  const auto got = Drain(&rx);
  ASSERT_EQ(got.size(), 12u);
  // The plugged four, then the newest eight: the oldest queued ones were dropped.
  for (std::uint32_t i = 0; i < 4; ++i) EXPECT_EQ(got[i].id, 0x100 + i);
  for (std::uint32_t i = 0; i < 8; ++i) EXPECT_EQ(got[4 + i].id, 0x100 + 12 + i);
  EXPECT_TRUE(Sh("ip link del dev vcan8"));
}

TEST(Vcan, WaitReadableTimesOut) {
  RawSocket rx(On("vcan1"));
  Drain(&rx, 5);
  timespec a{}, b{};
  clock_gettime(CLOCK_MONOTONIC, &a);
  EXPECT_FALSE(rx.WaitReadable(20'000'000));
  clock_gettime(CLOCK_MONOTONIC, &b);
  EXPECT_GE((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec), 19e6);
}

}  // namespace
}  // namespace cubreach::socketcan
