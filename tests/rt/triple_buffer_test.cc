#include "rt/triple_buffer.h"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <thread>
#include <vector>

namespace cubreach::rt {
namespace {

TEST(TripleBuffer, ReaderSeesLatestOnlyWhenFresh) {
  TripleBuffer<int> buffer;
  EXPECT_FALSE(buffer.Update());
  buffer.Write(1);
  buffer.Write(2);
  EXPECT_TRUE(buffer.Update());
  EXPECT_EQ(buffer.read_buffer(), 2) << "the older value is overwritten";
  EXPECT_FALSE(buffer.Update()) << "nothing new";
  EXPECT_EQ(buffer.read_buffer(), 2);
  buffer.write_buffer() = 3;
  buffer.Publish();
  EXPECT_TRUE(buffer.Update());
  EXPECT_EQ(buffer.read_buffer(), 3);
}

TEST(TripleBuffer, PresizedContainersAreReused) {
  TripleBuffer<std::vector<double>> buffer(std::vector<double>(20, 0.0));
  const double* first = buffer.write_buffer().data();
  for (int i = 0; i < 10; ++i) {
    std::vector<double>& w = buffer.write_buffer();
    ASSERT_EQ(w.size(), 20u);
    w[0] = i;
    buffer.Publish();
    buffer.Update();
  }
  // Buffers rotate among the same three allocations.
  std::array<const double*, 3> seen{};
  int distinct = 0;
  for (int i = 0; i < 6; ++i) {
    const double* p = buffer.write_buffer().data();
    bool known = false;
    for (int k = 0; k < distinct; ++k) known |= (seen[k] == p);
    if (!known) {
      ASSERT_LT(distinct, 3);
      seen[distinct++] = p;
    }
    buffer.Publish();
    buffer.Update();
  }
  (void)first;
  EXPECT_LE(distinct, 3);
}

struct Sample {
  std::uint64_t sequence{0};
  std::array<std::uint64_t, 32> copies{};  // all equal to sequence in a consistent sample
};

TEST(TripleBuffer, TwoThreadStressNeverTearsAndNeverGoesBack) {
  static TripleBuffer<Sample> buffer;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i <= 1'000'000; ++i) {
      Sample& s = buffer.write_buffer();
      s.sequence = i;
      s.copies.fill(i);
      buffer.Publish();
    }
    done = true;
  });
  std::uint64_t last = 0;
  std::uint64_t updates = 0;
  while (!done.load() || buffer.Update()) {
    if (!buffer.Update()) continue;
    const Sample& s = buffer.read_buffer();
    for (std::uint64_t c : s.copies) ASSERT_EQ(c, s.sequence) << "torn read";
    ASSERT_GT(s.sequence, last) << "went back in time";
    last = s.sequence;
    ++updates;
  }
  writer.join();
  buffer.Update();
  EXPECT_EQ(buffer.read_buffer().sequence, 1'000'000u) << "the last value is always delivered";
  EXPECT_GT(updates, 0u);
}

}  // namespace
}  // namespace cubreach::rt
