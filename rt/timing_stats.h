#pragma once

/// @file
/// Per-cycle timing of the control loop, recorded without allocation or locks: a wake-up
/// latency histogram in 1 µs bins, min/mean/max, compute time per cycle, overruns.
/// One thread (the loop) records; any thread may take a Snapshot at any time.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cubreach::rt {

/// A histogram of durations in 1 µs bins, [0, kBins) µs plus one overflow bin; exact
/// min, max and sum are kept beside it. Single writer, any number of readers.
class MicrosHistogram {
 public:
  static constexpr std::size_t kBins = 20'000;  // 20 ms: anything longer lands in overflow

  void Record(std::int64_t nanos);
  void Reset();

  struct Summary {
    std::uint64_t count{0};
    double min_us{0}, mean_us{0}, max_us{0};
    /// Percentiles as the upper edge of the 1 µs bin that holds them (like cyclictest).
    double p50_us{0}, p99_us{0}, p999_us{0};
  };
  Summary Summarize() const;
  /// Counts per bin (index = µs); the last element is the overflow bin.
  std::vector<std::uint64_t> Bins() const;

 private:
  static void Bump(std::atomic<std::uint64_t>* counter) {
    counter->store(counter->load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }
  std::array<std::atomic<std::uint64_t>, kBins + 1> bins_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> sum_ns_{0};
  std::atomic<std::int64_t> min_ns_{INT64_MAX};
  std::atomic<std::int64_t> max_ns_{0};
};

/// Percentile `q` in [0, 1] of a 1 µs-bin histogram, as the upper edge of its bin [µs].
double HistogramPercentile(const std::vector<std::uint64_t>& bins, double q);

/// The statistics the loop keeps about itself.
class TimingStats {
 public:
  /// Called by the loop once per cycle.
  void RecordCycle(std::int64_t wake_latency_ns, std::int64_t compute_ns) {
    wake_latency_.Record(wake_latency_ns);
    compute_.Record(compute_ns);
  }
  /// Called by the loop when a deadline was missed; `missed_periods` ≥ 1.
  void RecordOverrun(std::int64_t missed_periods) {
    overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    missed_periods_.store(missed_periods_.load(std::memory_order_relaxed) + missed_periods,
                          std::memory_order_relaxed);
  }
  void Reset();

  struct Snapshot {
    MicrosHistogram::Summary wake_latency;
    MicrosHistogram::Summary compute;
    std::uint64_t overruns{0};        ///< cycles that started after their next deadline
    std::uint64_t missed_periods{0};  ///< periods skipped or run late in total
  };
  Snapshot Take() const;
  const MicrosHistogram& wake_latency() const { return wake_latency_; }
  const MicrosHistogram& compute() const { return compute_; }

 private:
  MicrosHistogram wake_latency_;
  MicrosHistogram compute_;
  std::atomic<std::uint64_t> overruns_{0};
  std::atomic<std::uint64_t> missed_periods_{0};
};

/// One line per figure, for logs and `cubreach ctl status`.
std::string FormatSummary(const MicrosHistogram::Summary& s);

}  // namespace cubreach::rt
