#include "rt/timing_stats.h"

#include <algorithm>

#include <fmt/format.h>

namespace cubreach::rt {

void MicrosHistogram::Record(std::int64_t nanos) {
  const std::int64_t clamped = std::max<std::int64_t>(nanos, 0);
  const auto bin = static_cast<std::size_t>(std::min<std::int64_t>(clamped / 1000, kBins));
  Bump(&bins_[bin]);
  Bump(&count_);
  sum_ns_.store(sum_ns_.load(std::memory_order_relaxed) + clamped, std::memory_order_relaxed);
  if (clamped < min_ns_.load(std::memory_order_relaxed)) {
    min_ns_.store(clamped, std::memory_order_relaxed);
  }
  if (clamped > max_ns_.load(std::memory_order_relaxed)) {
    max_ns_.store(clamped, std::memory_order_relaxed);
  }
}

void MicrosHistogram::Reset() {
  for (auto& bin : bins_) bin.store(0, std::memory_order_relaxed);
  count_.store(0, std::memory_order_relaxed);
  sum_ns_.store(0, std::memory_order_relaxed);
  min_ns_.store(INT64_MAX, std::memory_order_relaxed);
  max_ns_.store(0, std::memory_order_relaxed);
}

std::vector<std::uint64_t> MicrosHistogram::Bins() const {
  std::vector<std::uint64_t> bins(bins_.size());
  for (std::size_t i = 0; i < bins_.size(); ++i) bins[i] = bins_[i].load(std::memory_order_relaxed);
  return bins;
}

double HistogramPercentile(const std::vector<std::uint64_t>& bins, double q) {
  std::uint64_t total = 0;
  for (std::uint64_t b : bins) total += b;
  if (total == 0) return 0.0;
  const auto rank = static_cast<std::uint64_t>(std::max(1.0, q * static_cast<double>(total) + 0.5));
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < bins.size(); ++i) {
    cumulative += bins[i];
    if (cumulative >= rank) return static_cast<double>(i + 1);
  }
  return static_cast<double>(bins.size());
}

MicrosHistogram::Summary MicrosHistogram::Summarize() const {
  Summary s;
  s.count = count_.load(std::memory_order_relaxed);
  if (s.count == 0) return s;
  const std::vector<std::uint64_t> bins = Bins();
  s.min_us = static_cast<double>(min_ns_.load(std::memory_order_relaxed)) / 1e3;
  s.max_us = static_cast<double>(max_ns_.load(std::memory_order_relaxed)) / 1e3;
  s.mean_us = static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / 1e3 /
              static_cast<double>(s.count);
  s.p50_us = HistogramPercentile(bins, 0.50);
  s.p99_us = HistogramPercentile(bins, 0.99);
  s.p999_us = HistogramPercentile(bins, 0.999);
  return s;
}

void TimingStats::Reset() {
  wake_latency_.Reset();
  compute_.Reset();
  overruns_.store(0, std::memory_order_relaxed);
  missed_periods_.store(0, std::memory_order_relaxed);
}

TimingStats::Snapshot TimingStats::Take() const {
  Snapshot s;
  s.wake_latency = wake_latency_.Summarize();
  s.compute = compute_.Summarize();
  s.overruns = overruns_.load(std::memory_order_relaxed);
  s.missed_periods = missed_periods_.load(std::memory_order_relaxed);
  return s;
}

std::string FormatSummary(const MicrosHistogram::Summary& s) {
  return fmt::format("n={} min={:.1f} mean={:.1f} p50={:.0f} p99={:.0f} p99.9={:.0f} max={:.1f} us",
                     s.count, s.min_us, s.mean_us, s.p50_us, s.p99_us, s.p999_us, s.max_us);
}

}  // namespace cubreach::rt
