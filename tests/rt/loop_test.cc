#include "rt/loop.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "rt/clock.h"

namespace cubreach::rt {
namespace {

void BusyFor(std::int64_t nanos) {
  const std::int64_t end = MonotonicNanos() + nanos;
  while (MonotonicNanos() < end) {
  }
}

TEST(Loop, KeepsThePeriodOnAverage) {
  Loop loop(LoopConfig{.period_s = 0.002});
  std::vector<std::int64_t> deadlines;
  deadlines.reserve(300);
  const std::int64_t start = MonotonicNanos();
  loop.Run([&](const CycleInfo& c) { deadlines.push_back(c.deadline_ns); }, 250);
  const std::int64_t elapsed = MonotonicNanos() - start;
  ASSERT_EQ(deadlines.size(), 250u);
  EXPECT_EQ(loop.cycles(), 250u);
  // Deadlines are exactly one period apart unless an overrun skipped some (on a loaded
  // machine); the run as a whole takes 250 periods within a tolerance.
  const auto& stats = loop.stats().Take();
  for (std::size_t i = 1; i < deadlines.size(); ++i) {
    EXPECT_EQ((deadlines[i] - deadlines[i - 1]) % 2'000'000, 0);
  }
  const std::int64_t expected = 250LL * 2'000'000 + static_cast<std::int64_t>(stats.missed_periods) * 2'000'000;
  EXPECT_GE(elapsed, expected);
  EXPECT_LT(elapsed, expected + 100'000'000) << "more than 100 ms late over 0.5 s";
  EXPECT_EQ(stats.wake_latency.count, 250u);
}

TEST(Loop, SkipMissedPolicyKeepsPhaseAndCountsMissedPeriods) {
  Loop loop(LoopConfig{.period_s = 0.001, .overrun_policy = OverrunPolicy::kSkipMissed});
  std::vector<CycleInfo> cycles;
  loop.Run(
      [&](const CycleInfo& c) {
        cycles.push_back(c);
        if (c.cycle == 2) BusyFor(3'500'000);  // 3.5 periods
      },
      6);
  ASSERT_EQ(cycles.size(), 6u);
  const std::int64_t base = cycles[0].deadline_ns;
  for (const CycleInfo& c : cycles) EXPECT_EQ((c.deadline_ns - base) % 1'000'000, 0) << "phase lost";
  // Cycle 2 started at base+2 ms and ended after base+5.5 ms: deadlines at +3, +4, +5 ms were
  // missed, the next cycle is due at +6 ms.
  EXPECT_GE(cycles[3].missed_periods, 3);
  EXPECT_EQ(cycles[3].deadline_ns - cycles[2].deadline_ns, (cycles[3].missed_periods + 1) * 1'000'000);
  const auto stats = loop.stats().Take();
  EXPECT_GE(stats.overruns, 1u);
  EXPECT_GE(stats.missed_periods, 3u);
}

TEST(Loop, RunImmediatelyPolicyStartsAtOnceAndRebases) {
  Loop loop(LoopConfig{.period_s = 0.001, .overrun_policy = OverrunPolicy::kRunImmediately});
  std::vector<CycleInfo> cycles;
  std::int64_t end_of_long_cycle = 0;
  loop.Run(
      [&](const CycleInfo& c) {
        cycles.push_back(c);
        if (c.cycle == 1) {
          BusyFor(3'500'000);
          end_of_long_cycle = MonotonicNanos();
        }
      },
      4);
  ASSERT_EQ(cycles.size(), 4u);
  EXPECT_GE(cycles[2].missed_periods, 3);
  // The late cycle starts right after the long one (not at a future deadline)...
  EXPECT_LT(cycles[2].wake_ns - end_of_long_cycle, 1'000'000);
  // ...and the schedule continues one period after that start (unless that cycle, too, was
  // delayed by a loaded machine, which then shows as missed periods).
  if (cycles[3].missed_periods == 0) {
    EXPECT_EQ(cycles[3].deadline_ns - cycles[2].deadline_ns, 1'000'000);
  }
  EXPECT_GE(loop.stats().Take().overruns, 1u);
}

TEST(Loop, StopFromAnotherThreadEndsRunWithinAPeriod) {
  Loop loop(LoopConfig{.period_s = 0.005});
  std::atomic<int> cycles{0};
  std::thread runner([&] { loop.Run([&](const CycleInfo&) { ++cycles; }); });
  while (cycles.load() < 3) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const std::int64_t stop_at = MonotonicNanos();
  loop.Stop();
  runner.join();
  EXPECT_LT(MonotonicNanos() - stop_at, 50'000'000);
  const int after = cycles.load();
  EXPECT_LE(after - 3, 2) << "cycles kept running after Stop";
}

TEST(Loop, StopFromTheBodyRunsNoFurtherCycle) {
  Loop loop(LoopConfig{.period_s = 0.001});
  int cycles = 0;
  loop.Run([&](const CycleInfo& c) {
    ++cycles;
    if (c.cycle == 4) loop.Stop();
  });
  EXPECT_EQ(cycles, 5);
}

TEST(Loop, RejectsANonPositivePeriod) {
  EXPECT_THROW(Loop(LoopConfig{.period_s = 0.0}), std::invalid_argument);
}

}  // namespace
}  // namespace cubreach::rt
