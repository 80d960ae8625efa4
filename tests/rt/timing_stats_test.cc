#include "rt/timing_stats.h"

#include <gtest/gtest.h>

namespace cubreach::rt {
namespace {

TEST(TimingStats, HistogramSummaryMatchesKnownSamples) {
  MicrosHistogram h;
  // 1000 samples: 0..999 ns * 1000, i.e. 0 µs .. 999 µs, one per bin.
  for (int i = 0; i < 1000; ++i) h.Record(static_cast<std::int64_t>(i) * 1000 + 500);
  const auto s = h.Summarize();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_DOUBLE_EQ(s.min_us, 0.5);
  EXPECT_DOUBLE_EQ(s.max_us, 999.5);
  EXPECT_NEAR(s.mean_us, 500.0, 1e-9);
  EXPECT_DOUBLE_EQ(s.p50_us, 500.0);  // upper edge of bin 499
  EXPECT_DOUBLE_EQ(s.p99_us, 990.0);
  EXPECT_DOUBLE_EQ(s.p999_us, 999.0);
}

TEST(TimingStats, OverflowAndNegativeValuesAreKept) {
  MicrosHistogram h;
  h.Record(-5);
  h.Record(50'000'000);  // 50 ms, beyond the bins
  const auto bins = h.Bins();
  EXPECT_EQ(bins.front(), 1u);
  EXPECT_EQ(bins.back(), 1u);
  EXPECT_DOUBLE_EQ(h.Summarize().max_us, 50'000.0);
}

TEST(TimingStats, CountsOverrunsAndResets) {
  TimingStats stats;
  stats.RecordCycle(10'000, 200'000);
  stats.RecordOverrun(3);
  stats.RecordOverrun(1);
  auto s = stats.Take();
  EXPECT_EQ(s.overruns, 2u);
  EXPECT_EQ(s.missed_periods, 4u);
  EXPECT_DOUBLE_EQ(s.compute.max_us, 200.0);
  stats.Reset();
  s = stats.Take();
  EXPECT_EQ(s.overruns, 0u);
  EXPECT_EQ(s.wake_latency.count, 0u);
}

TEST(TimingStats, PercentileOfAnExternalHistogram) {
  std::vector<std::uint64_t> bins(100, 0);
  bins[3] = 98;
  bins[40] = 2;
  EXPECT_DOUBLE_EQ(HistogramPercentile(bins, 0.5), 4.0);
  EXPECT_DOUBLE_EQ(HistogramPercentile(bins, 0.99), 41.0);
  EXPECT_DOUBLE_EQ(HistogramPercentile(std::vector<std::uint64_t>(5, 0), 0.5), 0.0);
}

}  // namespace
}  // namespace cubreach::rt
