#include "rt/spsc_ring.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <thread>

namespace cubreach::rt {
namespace {

TEST(SpscRing, FifoOrderFullAndEmpty) {
  SpscRing<int, 4> ring;
  int v = 0;
  EXPECT_FALSE(ring.TryPop(&v));
  EXPECT_TRUE(ring.TryPush(1));
  EXPECT_TRUE(ring.TryPush(2));
  EXPECT_TRUE(ring.TryPush(3));
  EXPECT_FALSE(ring.TryPush(4)) << "capacity is 3";
  EXPECT_EQ(ring.dropped(), 1u);
  EXPECT_EQ(ring.size(), 3u);
  for (int expected : {1, 2, 3}) {
    ASSERT_TRUE(ring.TryPop(&v));
    EXPECT_EQ(v, expected);
  }
  EXPECT_FALSE(ring.TryPop(&v));
  EXPECT_TRUE(ring.TryPush(5));  // wraps around
  ASSERT_TRUE(ring.TryPop(&v));
  EXPECT_EQ(v, 5);
}

struct Record {
  std::uint64_t sequence;
  std::uint64_t check;  // a function of sequence: a torn copy would not match
  double payload[6];
};

TEST(SpscRing, TwoThreadStressDeliversEverythingInOrderUntorn) {
  constexpr std::uint64_t kCount = 2'000'000;
  static SpscRing<Record, 1024> ring;
  std::thread producer([] {
    for (std::uint64_t i = 0; i < kCount;) {
      Record r{i, i * 2654435761u, {}};
      for (double& p : r.payload) p = static_cast<double>(i);
      if (ring.TryPush(r)) ++i;
    }
  });
  std::uint64_t expected = 0;
  Record r{};
  while (expected < kCount) {
    if (!ring.TryPop(&r)) continue;
    ASSERT_EQ(r.sequence, expected);
    ASSERT_EQ(r.check, expected * 2654435761u);
    for (double p : r.payload) ASSERT_EQ(p, static_cast<double>(expected));
    ++expected;
  }
  producer.join();
  EXPECT_EQ(ring.size(), 0u);
}

}  // namespace
}  // namespace cubreach::rt
