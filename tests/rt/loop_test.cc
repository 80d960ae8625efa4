#include "rt/loop.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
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
  std::int64_t woke_early = 0;
  std::int64_t skipped = 0;  // as each cycle was told: the stats also count an overrun of the last
  const std::int64_t start = MonotonicNanos();
  loop.Run(
      [&](const CycleInfo& c) {
        deadlines.push_back(c.deadline_ns);
        woke_early += c.wake_ns < c.deadline_ns;
        skipped += c.missed_periods;
      },
      250);
  const std::int64_t elapsed = MonotonicNanos() - start;
  ASSERT_EQ(deadlines.size(), 250u);
  EXPECT_EQ(loop.cycles(), 250u);
  // Deadlines are exactly one period apart unless an overrun skipped some (on a loaded
  // machine), the first one period after the call.
  EXPECT_GE(deadlines.front() - start, 2'000'000);
  const auto& stats = loop.stats().Take();
  for (std::size_t i = 1; i < deadlines.size(); ++i) {
    EXPECT_EQ((deadlines[i] - deadlines[i - 1]) % 2'000'000, 0);
  }
  // The schedule itself: the last deadline is exactly 249 periods, plus those skipped, after
  // the first, every cycle woke at or after its deadline, and the run lasted at least that long.
  // (How late a loaded machine wakes the thread is the scheduler's, measured in bench/rt.)
  EXPECT_GE(static_cast<std::int64_t>(stats.missed_periods), skipped);
  EXPECT_EQ(deadlines.back() - deadlines.front(), (249 + skipped) * 2'000'000);
  EXPECT_GE(elapsed, (250 + skipped) * 2'000'000);
  EXPECT_EQ(stats.wake_latency.count, 250u);
  EXPECT_EQ(woke_early, 0) << "cycles woke before their deadline";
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
  // The late cycle is due the moment the long one ended (the schedule is re-based on it, not
  // on a future deadline of the old phase), and it did not start before that...
  EXPECT_GE(cycles[2].deadline_ns, end_of_long_cycle);
  EXPECT_LT(cycles[2].deadline_ns - end_of_long_cycle, 1'000'000) << "re-based on a later time";
  EXPECT_NE((cycles[2].deadline_ns - cycles[0].deadline_ns) % 1'000'000, 0)
      << "kept the old phase instead of re-basing";
  EXPECT_GE(cycles[2].wake_ns, cycles[2].deadline_ns);
  // ...and the schedule continues one period after that start (unless that cycle, too, was
  // delayed by a loaded machine, which then shows as missed periods).
  if (cycles[3].missed_periods == 0) {
    EXPECT_EQ(cycles[3].deadline_ns - cycles[2].deadline_ns, 1'000'000);
  }
  EXPECT_GE(loop.stats().Take().overruns, 1u);
}

TEST(Loop, StopFromAnotherThreadEndsRunWithinAPeriod) {
  // Run() returns at its next wake-up after Stop(): no cycle starts after the stop, and the
  // return comes one period later at the latest. How long a busy machine then takes to run the
  // woken thread is not the loop's, so the return is timed in three trials (each checked for
  // cycles after the stop) and the quickest must be within the period plus 10 ms of slack.
  std::int64_t quickest_ns = INT64_MAX;
  for (int trial = 0; trial < 3; ++trial) {
    Loop loop(LoopConfig{.period_s = 0.005});
    std::atomic<int> cycles{0};
    std::atomic<std::int64_t> last_start{0};
    std::atomic<std::int64_t> returned_at{0};
    std::thread runner([&] {
      loop.Run([&](const CycleInfo& c) {
        last_start = c.wake_ns;
        ++cycles;
      });
      returned_at = MonotonicNanos();
    });
    while (cycles.load() < 3) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const std::int64_t stop_at = MonotonicNanos();
    loop.Stop();
    runner.join();
    EXPECT_LT(last_start.load(), stop_at) << "a cycle started after Stop (trial " << trial << ")";
    quickest_ns = std::min(quickest_ns, returned_at.load() - stop_at);
  }
  EXPECT_LT(quickest_ns, 5'000'000 + 10'000'000) << "Run returned more than a period after Stop";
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
